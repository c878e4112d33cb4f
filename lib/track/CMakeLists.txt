guise_stage(track PUBLIC guise_core)
