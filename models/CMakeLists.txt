# Tools that rebuild the committed models in this folder from registry data
# (scripts/fetch-data); docs/models.md says how. The tests check the committed files
# are what these tools produce, byte for byte.
add_executable(build_shape_model build_shape_model.cpp)
target_link_libraries(build_shape_model PRIVATE guise_track)

add_executable(train_failure_detector train_failure_detector.cpp)
target_link_libraries(train_failure_detector PRIVATE guise_track opencv_videoio opencv_imgcodecs)
