guise_stage(ipc PUBLIC guise_core)
