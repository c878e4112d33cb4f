#include "ipc/activation.hpp"

#include <fcntl.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <systemd/sd-daemon.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>

#include <fmt/format.h>

namespace guise::ipc {
namespace {

int socket_option(int fd, int option) {
  int value = -1;
  socklen_t len = sizeof(value);
  if (::getsockopt(fd, SOL_SOCKET, option, &value, &len) != 0) return -1;
  return value;
}

std::string family_name(int family) {
  switch (family) {
    case AF_UNIX: return "AF_UNIX";
    case AF_INET: return "AF_INET";
    case AF_INET6: return "AF_INET6";
    case AF_NETLINK: return "AF_NETLINK";
    case AF_PACKET: return "AF_PACKET";
    default: return fmt::format("address family {}", family);
  }
}

std::string type_name(int type) {
  switch (type) {
    case SOCK_STREAM: return "SOCK_STREAM";
    case SOCK_DGRAM: return "SOCK_DGRAM";
    case SOCK_SEQPACKET: return "SOCK_SEQPACKET";
    case SOCK_RAW: return "SOCK_RAW";
    default: return fmt::format("socket type {}", type);
  }
}

/// What /proc says the descriptor refers to ("/tmp/x", "pipe:[123]"), or "" when unknown.
std::string proc_target(int fd) {
  char buf[4096];
  const ssize_t n = ::readlink(fmt::format("/proc/self/fd/{}", fd).c_str(), buf, sizeof(buf) - 1);
  return n > 0 ? std::string(buf, static_cast<std::size_t>(n)) : std::string();
}

std::string env_or(const char* name, const char* fallback) {
  const char* v = std::getenv(name);
  return v ? v : fallback;
}

constexpr const char* kSocketUnitHint =
    "guised needs exactly one listening Unix stream socket: guised.socket must have a single "
    "ListenStream=%t/guise/control.sock, Accept=no and no other Listen*= line (see "
    "systemd/guised.socket and docs/ipc.md, \"Socket activation\")";

}  // namespace

std::filesystem::path bound_path(int fd) {
  sockaddr_un addr{};
  socklen_t len = sizeof(addr);
  if (::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len) != 0 || addr.sun_family != AF_UNIX) {
    return {};
  }
  const std::size_t max = len > offsetof(sockaddr_un, sun_path) ? len - offsetof(sockaddr_un, sun_path) : 0;
  if (max == 0 || addr.sun_path[0] == '\0') return {};  // unnamed or abstract
  return std::filesystem::path(std::string(addr.sun_path, ::strnlen(addr.sun_path, max)));
}

std::string describe_fd(int fd) {
  struct stat st {};
  if (::fstat(fd, &st) != 0) return fmt::format("not an open file descriptor ({})", std::strerror(errno));
  if (S_ISSOCK(st.st_mode)) {
    const int family = socket_option(fd, SO_DOMAIN);
    const int type = socket_option(fd, SO_TYPE);
    std::string what = fmt::format("an {} {} socket", family_name(family), type_name(type));
    if (type == SOCK_STREAM || type == SOCK_SEQPACKET) {
      if (socket_option(fd, SO_ACCEPTCONN) == 1) {
        what += " listening";
        if (const auto p = bound_path(fd); !p.empty()) what += " on " + p.string();
      } else {
        what += " that is not listening (a single connection, as Accept=yes passes)";
      }
    }
    return what;
  }
  const char* kind = S_ISREG(st.st_mode)    ? "a regular file"
                     : S_ISFIFO(st.st_mode) ? "a pipe (FIFO)"
                     : S_ISCHR(st.st_mode)  ? "a character device"
                     : S_ISBLK(st.st_mode)  ? "a block device"
                     : S_ISDIR(st.st_mode)  ? "a directory"
                                            : "not a socket";
  const std::string target = proc_target(fd);
  return target.empty() ? std::string(kind) : fmt::format("{} ({})", kind, target);
}

Result<void> check_listening_unix_socket(int fd) {
  struct stat st {};
  if (::fstat(fd, &st) == 0 && S_ISSOCK(st.st_mode) && socket_option(fd, SO_DOMAIN) == AF_UNIX &&
      socket_option(fd, SO_TYPE) == SOCK_STREAM && socket_option(fd, SO_ACCEPTCONN) == 1) {
    return {};
  }
  return make_error(Errc::kInvalidArgument,
                    fmt::format("fd {} is {}, not a listening AF_UNIX SOCK_STREAM socket", fd,
                                describe_fd(fd)));
}

Result<std::optional<io::UniqueFd>> take_activation_socket() {
  // Kept for the messages: sd_listen_fds() clears them from the environment.
  const std::string listen_fds = env_or("LISTEN_FDS", "");
  const std::string listen_pid = env_or("LISTEN_PID", "");
  const int n = sd_listen_fds(1);
  if (n < 0) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("socket activation: LISTEN_FDS={} LISTEN_PID={} cannot be used "
                                  "({}); {}",
                                  listen_fds, listen_pid, std::strerror(-n), kSocketUnitHint));
  }
  if (n == 0) return std::optional<io::UniqueFd>();
  // Whatever happens next, what systemd passed must not leak into programs guised starts.
  for (int fd = SD_LISTEN_FDS_START; fd < SD_LISTEN_FDS_START + n; ++fd) {
    ::fcntl(fd, F_SETFD, FD_CLOEXEC);
  }
  if (n > 1) {
    std::string which;
    for (int fd = SD_LISTEN_FDS_START; fd < SD_LISTEN_FDS_START + n; ++fd) {
      which += fmt::format("{}fd {}: {}", which.empty() ? "" : "; ", fd, describe_fd(fd));
      ::close(fd);
    }
    return make_error(Errc::kInvalidArgument,
                      fmt::format("socket activation passed {} file descriptors (LISTEN_FDS={}: "
                                  "{}); {}",
                                  n, listen_fds, which, kSocketUnitHint));
  }
  io::UniqueFd fd(SD_LISTEN_FDS_START);
  if (sd_is_socket_unix(fd.get(), SOCK_STREAM, 1, nullptr, 0) <= 0) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("socket activation passed fd {} (LISTEN_FDS=1), which is {}; {}",
                                  fd.get(), describe_fd(fd.get()), kSocketUnitHint));
  }
  return std::optional<io::UniqueFd>(std::move(fd));
}

}  // namespace guise::ipc
