guise_stage(track PUBLIC guise_core opencv_core opencv_imgproc opencv_objdetect opencv_videoio
                         opencv_imgcodecs Eigen3::Eigen
            PRIVATE dlib::dlib)
# Models committed under models/ (built by the tools there) are found in the source tree
# during development and under the data dir once installed; GUISE_MODEL_DIR overrides both.
target_compile_definitions(guise_track PRIVATE
    GUISE_SOURCE_MODEL_DIR="${PROJECT_SOURCE_DIR}/models"
    GUISE_INSTALLED_MODEL_DIR="${GUISE_DATADIR}/models")
