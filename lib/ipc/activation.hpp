#pragma once

#include <filesystem>
#include <optional>
#include <string>

#include "core/result.hpp"
#include "io/fd.hpp"

namespace guise::ipc {

/// \brief Takes the control socket systemd passed by socket activation (guised.socket,
/// sd_listen_fds(3)), or nullopt when guised was started without one.
///
/// Without LISTEN_FDS, or with a LISTEN_PID that names another process (the variables were
/// meant for a parent), the result is nullopt. Exactly one listening AF_UNIX SOCK_STREAM
/// socket is taken and marked close-on-exec. Anything else — several descriptors, a file, a
/// datagram socket, a connection from Accept=yes — is an error (kInvalidArgument) that names
/// what was passed and what guised.socket should say instead. LISTEN_PID, LISTEN_FDS and
/// LISTEN_FDNAMES are removed from the environment either way, so that nothing guised
/// starts mistakes them for its own. Call it once, early, from the main thread.
Result<std::optional<io::UniqueFd>> take_activation_socket();

/// \brief Ok when \p fd is a listening AF_UNIX SOCK_STREAM socket; otherwise an error
/// (kInvalidArgument) that says what \p fd is instead.
Result<void> check_listening_unix_socket(int fd);

/// \brief What \p fd is, for error messages: "a regular file (/tmp/x)", "an AF_UNIX
/// SOCK_DGRAM socket", "an AF_UNIX SOCK_STREAM socket that is not listening", ...
std::string describe_fd(int fd);

/// \brief The file-system path \p fd (an AF_UNIX socket) is bound to; empty for an unnamed
/// or abstract socket, or when \p fd is not an AF_UNIX socket.
std::filesystem::path bound_path(int fd);

}  // namespace guise::ipc
