# libsystemd: sd_listen_fds() and sd_is_socket_unix() for socket activation (activation.cpp).
guise_stage(ipc PUBLIC guise_core guise_io nlohmann_json::nlohmann_json PRIVATE PkgConfig::SYSTEMD)
