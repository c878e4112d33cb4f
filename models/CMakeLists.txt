# Tools that rebuild the committed models in this folder from registry data
# (scripts/fetch-data); docs/models.md says how. The tests check the committed files
# are what these tools produce, byte for byte.
#
# guise_training: what only these tools (and the rebuild tests) need: the registry data
# they read (training_data) and the failure detector's training (failure_training).
add_library(guise_training STATIC training_data.cpp failure_training.cpp)
target_include_directories(guise_training PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(guise_training PUBLIC guise_track
                      PRIVATE guise_avatar dlib::dlib opencv_videoio opencv_imgcodecs)

add_executable(build_shape_model build_shape_model.cpp)
target_link_libraries(build_shape_model PRIVATE guise_training)

add_executable(train_failure_detector train_failure_detector.cpp)
target_link_libraries(train_failure_detector PRIVATE guise_training opencv_videoio opencv_imgcodecs)

add_executable(train_texture_basis train_texture_basis.cpp)
target_link_libraries(train_texture_basis PRIVATE guise_training guise_render opencv_videoio)

# Expression synthesis M_e (eq. 8) from a multi-subject expression database; no such
# database is in the registries, so no trained model is committed (docs/transfer.md).
add_executable(train_expression_synthesis train_expression_synthesis.cpp)
target_link_libraries(train_expression_synthesis PRIVATE guise_transfer)

# The tracker (and the pipeline, for texture_basis.txt) looks for them under ${GUISE_DATADIR}/models once installed.
install(FILES shape_model.txt failure_svm.txt texture_basis.txt DESTINATION ${GUISE_INSTALL_DATADIR}/models)
