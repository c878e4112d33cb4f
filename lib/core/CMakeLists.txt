# Two libraries (explicit lists, docs/design.md):
#   guise_base  errors and Result, logging, the monotonic clock: no OpenCV, so the control
#               protocol and guisectl link only this (and start without loading OpenCV);
#   guise_core  frames, pixel formats, the MJPEG decoder and OpenCV's thread count, over
#               OpenCV and libjpeg-turbo.
add_library(guise_base STATIC clock.cpp error.cpp log.cpp)
target_include_directories(guise_base PUBLIC ${PROJECT_SOURCE_DIR}/lib)
target_link_libraries(guise_base PUBLIC fmt::fmt spdlog::spdlog Threads::Threads)
add_library(guise_core STATIC frame.cpp mjpeg_decoder.cpp opencv_threads.cpp pixel_format.cpp)
target_link_libraries(guise_core PUBLIC guise_base opencv_core opencv_imgproc
                      PRIVATE PkgConfig::TURBOJPEG)
