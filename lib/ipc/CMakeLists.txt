guise_stage(ipc PUBLIC guise_core guise_io nlohmann_json::nlohmann_json)
