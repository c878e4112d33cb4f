# The quality evaluation (docs/rendering.md, "Quality"): an independent landmarker (plain
# dlib, none of the tracker's smoothing), the naive puppet baseline, PSNR/SSIM, smear and
# privacy measures. Benchmarks and the slow tests use it; guised and guisectl do not.
add_library(guise_eval STATIC quality.cpp performance.cpp)
target_include_directories(guise_eval PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(guise_eval PUBLIC guise_pipeline PRIVATE dlib::dlib)
