# The preview window (GLFW, legacy GL 2.1 blits) as a module, guise-preview.so, which
# io::open_preview_sink() loads with dlopen() the first time a preview is asked for: a
# headless guised links no GLFW or desktop GL. It uses only header code of lib/core and
# lib/io (the Sink interface, frames, errors), so it links none of guise's static libraries.
add_library(guise_preview MODULE preview_sink.cpp)
set_target_properties(guise_preview PROPERTIES PREFIX "" OUTPUT_NAME guise-preview
                      LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/${GUISE_PREVIEW_MODULE_SUBDIR})
target_include_directories(guise_preview PRIVATE ${PROJECT_SOURCE_DIR}/lib)
target_link_libraries(guise_preview PRIVATE glfw OpenGL::GL opencv_core opencv_imgproc
                      Eigen3::Eigen fmt::fmt spdlog::spdlog Threads::Threads)
install(TARGETS guise_preview LIBRARY DESTINATION ${GUISE_PREVIEW_MODULE_SUBDIR})
