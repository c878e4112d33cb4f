# The daemon's engine: its threads, the hand-over slots, the clock and the camera's reopen
# policy, the config -> settings mapping, the control handlers and the daemon's files.
# guised (daemon/) is the wiring over it; tests/runtime tests it.
# libsystemd: the watchdog ping and STATUS= of the output thread (sd_notify).
guise_stage(runtime PUBLIC guise_pipeline guise_config guise_io guise_ipc nlohmann_json::nlohmann_json
            PRIVATE PkgConfig::SYSTEMD)
