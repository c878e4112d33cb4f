guise_stage(track PUBLIC guise_core opencv_core opencv_imgproc opencv_objdetect opencv_videoio
                         opencv_imgcodecs Eigen3::Eigen
            PRIVATE dlib::dlib)
# Models committed under models/ (built by the tools there) are found in the source tree
# during development and under the data dir once installed; GUISE_MODEL_DIR overrides both.
target_compile_definitions(guise_track PRIVATE
    GUISE_SOURCE_MODEL_DIR="${PROJECT_SOURCE_DIR}/models"
    GUISE_INSTALLED_MODEL_DIR="${GUISE_DATADIR}/models")
# Sanitizer builds (tests/sanitize/run.sh): dlib's HOG scan (hog.cpp, dlib's template code
# and nothing of guise's) is not instrumented, like the prebuilt OpenCV and libdlib. With it
# instrumented, ASan's unit and CLI tests spent about nine tenths of their time there
# (ImportAvatar.AnnotatesTheMenpoPhotos: 87 s, 8 s without).
if(GUISE_SANITIZE)
  set_source_files_properties(hog.cpp PROPERTIES COMPILE_OPTIONS "-fno-sanitize=all")
endif()
