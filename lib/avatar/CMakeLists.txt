guise_stage(avatar PUBLIC guise_core Eigen3::Eigen)
