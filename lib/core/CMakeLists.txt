guise_stage(core PUBLIC opencv_core opencv_imgproc fmt::fmt spdlog::spdlog Threads::Threads
            PRIVATE PkgConfig::TURBOJPEG)
