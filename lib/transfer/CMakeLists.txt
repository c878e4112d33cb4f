guise_stage(transfer PUBLIC guise_core)
