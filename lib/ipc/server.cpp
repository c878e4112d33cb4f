#include "ipc/server.hpp"

#include <fcntl.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "ipc/activation.hpp"

namespace guise::ipc {
namespace {

constexpr std::size_t kMaxPendingEvents = 1024;

Result<sockaddr_un> make_address(const std::filesystem::path& path) {
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  const std::string s = path.string();
  if (s.size() >= sizeof(addr.sun_path)) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("{}: socket path longer than {} bytes; set a shorter "
                                  "[daemon] socket", s, sizeof(addr.sun_path) - 1));
  }
  std::memcpy(addr.sun_path, s.c_str(), s.size() + 1);
  return addr;
}

}  // namespace

std::filesystem::path default_socket_path() {
  if (const char* x = std::getenv("XDG_RUNTIME_DIR"); x && *x) {
    return std::filesystem::path(x) / "guise/control.sock";
  }
  return std::filesystem::path(fmt::format("/run/user/{}", getuid())) / "guise/control.sock";
}

Server::Server(std::filesystem::path path, bool owns_path, io::UniqueFd listen_fd,
               io::UniqueFd wake_fd, Handler handler, std::string version, ServerLimits limits)
    : path_(std::move(path)),
      owns_path_(owns_path),
      listen_fd_(std::move(listen_fd)),
      wake_fd_(std::move(wake_fd)),
      handler_(std::move(handler)),
      version_(std::move(version)),
      limits_(limits) {}

Server::~Server() {
  // An adopted socket's file is systemd's: it keeps listening on it while guised is down.
  if (!owns_path_) return;
  // Remove our socket file, but only if it is still ours (same inode as our bound socket).
  struct stat ours {}, now {};
  if (listen_fd_ && ::fstat(listen_fd_.get(), &ours) == 0 && ::stat(path_.c_str(), &now) == 0 &&
      S_ISSOCK(now.st_mode)) {
    ::unlink(path_.c_str());
  }
}

Result<std::unique_ptr<Server>> Server::create(const std::filesystem::path& path, Handler handler,
                                               std::string version, ServerLimits limits) {
  auto addr = make_address(path);
  if (!addr) return addr.error();
  // The folder we create is private (0700). An existing folder keeps its permissions:
  // a --socket in /tmp must not make /tmp private; the socket itself is always 0600.
  const auto dir = path.parent_path();
  std::error_code ec;
  if (!std::filesystem::exists(dir, ec)) {
    std::filesystem::create_directories(dir, ec);
    if (ec || ::chmod(dir.c_str(), 0700) != 0) {
      return make_error(Errc::kIo, fmt::format("{}: cannot create the socket directory: {}",
                                               dir.string(), ec ? ec.message() : std::strerror(errno)));
    }
  }
  io::UniqueFd fd(::socket(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0));
  if (!fd) return make_error(Errc::kIo, fmt::format("socket(): {}", std::strerror(errno)));

  struct stat st {};
  if (::lstat(path.c_str(), &st) == 0) {
    if (!S_ISSOCK(st.st_mode)) {
      return make_error(Errc::kBusy, fmt::format("{}: exists and is not a socket; remove it or set "
                                                 "another [daemon] socket", path.string()));
    }
    // Someone answering there means another daemon: refuse. Nobody: a stale file.
    io::UniqueFd probe(::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0));
    if (::connect(probe.get(), reinterpret_cast<const sockaddr*>(&*addr), sizeof(*addr)) == 0) {
      return make_error(Errc::kBusy,
                        fmt::format("{}: another guised is already running on this socket (or "
                                    "guised.socket listens there); stop it first (systemctl "
                                    "--user stop guised.socket guised) or use another [daemon] "
                                    "socket", path.string()));
    }
    spdlog::info("control: replacing the stale socket {} left by a daemon that stopped",
                 path.string());
    ::unlink(path.c_str());
  }
  const mode_t old_umask = ::umask(0177);  // the socket is created 0600
  const int bound = ::bind(fd.get(), reinterpret_cast<const sockaddr*>(&*addr), sizeof(*addr));
  ::umask(old_umask);
  if (bound != 0 || ::listen(fd.get(), 64) != 0) {
    return make_error(Errc::kIo, fmt::format("{}: cannot listen: {}", path.string(), std::strerror(errno)));
  }
  io::UniqueFd wake(::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC));
  if (!wake) return make_error(Errc::kIo, fmt::format("eventfd(): {}", std::strerror(errno)));
  return std::unique_ptr<Server>(new Server(path, true, std::move(fd), std::move(wake),
                                            std::move(handler), std::move(version), limits));
}

Result<std::unique_ptr<Server>> Server::adopt(io::UniqueFd listen_fd, Handler handler,
                                              std::string version, ServerLimits limits) {
  if (auto ok = check_listening_unix_socket(listen_fd.get()); !ok) return ok.error();
  // accept_clients() drains the backlog until EAGAIN: an inherited socket may be blocking.
  // O_NONBLOCK is shared with systemd's copy of the descriptor, which does not mind: it
  // only polls the socket while guised is not running.
  const int flags = ::fcntl(listen_fd.get(), F_GETFL);
  if (flags < 0 || ::fcntl(listen_fd.get(), F_SETFL, flags | O_NONBLOCK) != 0 ||
      ::fcntl(listen_fd.get(), F_SETFD, FD_CLOEXEC) != 0) {
    return make_error(Errc::kIo, fmt::format("fd {}: cannot make the inherited control socket "
                                             "non-blocking: {}", listen_fd.get(), std::strerror(errno)));
  }
  io::UniqueFd wake(::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC));
  if (!wake) return make_error(Errc::kIo, fmt::format("eventfd(): {}", std::strerror(errno)));
  std::filesystem::path path = bound_path(listen_fd.get());
  return std::unique_ptr<Server>(new Server(std::move(path), false, std::move(listen_fd),
                                            std::move(wake), std::move(handler), std::move(version),
                                            limits));
}

void Server::wake() {
  const std::uint64_t one = 1;
  [[maybe_unused]] ssize_t n = ::write(wake_fd_.get(), &one, sizeof(one));
}

void Server::stop() {
  {
    std::lock_guard lock(events_mutex_);
    stop_requested_ = true;
  }
  wake();
}

void Server::post_event(std::string_view event, const nlohmann::json& data) {
  {
    std::lock_guard lock(events_mutex_);
    if (events_.size() >= kMaxPendingEvents) events_.pop_front();
    events_.push_back(event_line(event, data));
  }
  wake();
}

std::size_t Server::client_count() const { return clients_.size(); }

void Server::queue(Client& c, const std::string& line) {
  if (c.out.size() + line.size() > limits_.max_pending_output) {
    spdlog::warn("control: a client stopped reading ({} bytes unread); disconnecting it",
                 c.out.size());
    c.out.clear();
    c.fd.reset();
    return;
  }
  c.out += line;
}

void Server::accept_clients() {
  for (;;) {
    io::UniqueFd fd(::accept4(listen_fd_.get(), nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC));
    if (!fd) return;  // EAGAIN: no more
    ucred cred{};
    socklen_t len = sizeof(cred);
    if (::getsockopt(fd.get(), SOL_SOCKET, SO_PEERCRED, &cred, &len) != 0 ||
        (cred.uid != ::getuid() && cred.uid != 0)) {
      const std::string line = error_line(std::nullopt, Code::kPermission,
                                          "only the user running guised (and root) may control it");
      [[maybe_unused]] ssize_t n = ::send(fd.get(), line.data(), line.size(), MSG_NOSIGNAL);
      spdlog::warn("control: refused a client with uid {}", cred.uid);
      continue;
    }
    if (clients_.size() >= limits_.max_clients) {
      const std::string line = error_line(std::nullopt, Code::kBusy,
                                          fmt::format("too many clients (limit {})", limits_.max_clients));
      [[maybe_unused]] ssize_t n = ::send(fd.get(), line.data(), line.size(), MSG_NOSIGNAL);
      continue;
    }
    auto c = std::make_unique<Client>();
    c->fd = std::move(fd);
    queue(*c, greeting_line(version_));
    clients_.push_back(std::move(c));
  }
}

void Server::handle_line(Client& c, std::string_view line) {
  if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
  if (line.empty()) return;
  auto parsed = parse_request(line);
  if (auto* err = std::get_if<ProtocolError>(&parsed)) {
    queue(c, error_line(std::nullopt, err->code, err->message));
    return;
  }
  Request& req = std::get<Request>(parsed);
  if (auto err = check_request(req)) {
    queue(c, error_line(req.id, err->code, err->message));
    return;
  }
  if (req.cmd == "subscribe") {
    c.subscribed = true;
    queue(c, result_line(req.id, {{"subscribed", true}}));
    return;
  }
  if (req.cmd == "commands") {
    nlohmann::json list = nlohmann::json::array();
    for (const auto& spec : command_table()) {
      list.push_back({{"name", spec.name}, {"usage", spec.usage}, {"help", spec.help}});
    }
    queue(c, result_line(req.id, list));
    return;
  }
  auto result = handler_(req);
  if (result) {
    queue(c, result_line(req.id, *result));
  } else {
    queue(c, error_line(req.id, code_for(result.error().code), result.error().message));
  }
}

void Server::read_client(Client& c) {
  char buf[8192];
  for (;;) {
    const ssize_t n = ::recv(c.fd.get(), buf, sizeof(buf), 0);
    if (n == 0) {  // peer closed; answer what it sent, then close
      c.closing = true;
      break;
    }
    if (n < 0) {
      if (errno == EINTR) continue;
      if (errno != EAGAIN && errno != EWOULDBLOCK) c.fd.reset();
      break;
    }
    c.in.append(buf, static_cast<std::size_t>(n));
    std::size_t start = 0;
    for (;;) {
      const std::size_t nl = c.in.find('\n', start);
      if (nl == std::string::npos) break;
      handle_line(c, std::string_view(c.in).substr(start, nl - start));
      if (!c.fd) return;
      start = nl + 1;
    }
    c.in.erase(0, start);
    if (c.in.size() > kMaxRequestBytes) {
      queue(c, error_line(std::nullopt, Code::kTooLarge,
                          fmt::format("request over the {} byte limit; connection closed",
                                      kMaxRequestBytes)));
      c.in.clear();
      c.closing = true;
      break;
    }
  }
  if (c.closing && !c.in.empty() && c.fd) {  // a last line without '\n'
    handle_line(c, c.in);
    c.in.clear();
  }
}

void Server::write_client(Client& c) {
  while (!c.out.empty() && c.fd) {
    const ssize_t n = ::send(c.fd.get(), c.out.data(), c.out.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n < 0) {
      if (errno == EINTR) continue;
      if (errno != EAGAIN && errno != EWOULDBLOCK) c.fd.reset();
      return;
    }
    c.out.erase(0, static_cast<std::size_t>(n));
  }
  if (c.closing && c.out.empty()) c.fd.reset();
}

void Server::run() {
  std::vector<pollfd> fds;
  for (;;) {
    {
      std::deque<std::string> events;
      {
        std::lock_guard lock(events_mutex_);
        if (stop_requested_) return;
        events.swap(events_);
      }
      for (const auto& e : events) {
        for (auto& c : clients_) {
          if (c->subscribed && c->fd) queue(*c, e);
        }
      }
    }
    for (auto& c : clients_) {
      if (c->fd) write_client(*c);
    }
    std::erase_if(clients_, [](const auto& c) { return !c->fd; });

    fds.clear();
    fds.push_back({listen_fd_.get(), POLLIN, 0});
    fds.push_back({wake_fd_.get(), POLLIN, 0});
    for (auto& c : clients_) {
      fds.push_back({c->fd.get(), static_cast<short>((c->closing ? 0 : POLLIN) | (c->out.empty() ? 0 : POLLOUT)), 0});
    }
    if (::poll(fds.data(), fds.size(), -1) < 0) {
      if (errno == EINTR) continue;
      spdlog::error("control: poll failed: {}", std::strerror(errno));
      return;
    }
    if (fds[1].revents & POLLIN) {
      std::uint64_t v;
      [[maybe_unused]] ssize_t n = ::read(wake_fd_.get(), &v, sizeof(v));
    }
    // Clients first (indices match clients_), then new connections.
    for (std::size_t i = 0; i < clients_.size(); ++i) {
      Client& c = *clients_[i];
      const short re = fds[i + 2].revents;
      if (!c.fd) continue;
      if (re & (POLLIN | POLLHUP | POLLERR)) read_client(c);
      if (c.fd && (re & POLLOUT)) write_client(c);
    }
    if (fds[0].revents & POLLIN) accept_clients();
  }
}

}  // namespace guise::ipc
