# io/fd.hpp is header-only: the protocol needs no more of io (guisectl links only this).
# libsystemd: sd_listen_fds() and sd_is_socket_unix() for socket activation (activation.cpp).
guise_stage(ipc PUBLIC guise_base nlohmann_json::nlohmann_json PRIVATE PkgConfig::SYSTEMD)
