guise_stage(avatar PUBLIC guise_core guise_track Eigen3::Eigen
            PRIVATE nlohmann_json::nlohmann_json opencv_imgcodecs)
