guise_stage(pipeline PUBLIC guise_core guise_io guise_render guise_track guise_avatar guise_transfer guise_config
            PRIVATE nlohmann_json::nlohmann_json)
