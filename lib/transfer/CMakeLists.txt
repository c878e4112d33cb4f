guise_stage(transfer PUBLIC guise_core guise_avatar guise_track Eigen3::Eigen)
