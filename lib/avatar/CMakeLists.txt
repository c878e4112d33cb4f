guise_stage(avatar PUBLIC guise_core)
