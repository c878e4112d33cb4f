guise_stage(config PUBLIC guise_core PRIVATE PkgConfig::TOMLPP)
