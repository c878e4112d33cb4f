guise_stage(ipc PUBLIC guise_core nlohmann_json::nlohmann_json)
