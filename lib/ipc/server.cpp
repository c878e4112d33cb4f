#include "ipc/server.hpp"

#include <fcntl.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/inotify.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <deque>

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

/// Lines for the server's thread from other threads; shared with every Responder, so a
/// reply that comes after the server is gone goes nowhere instead of crashing.
struct Server::Mailbox {
  struct Directed {
    std::uint64_t client;
    std::string line;
    bool final;  ///< the reply: the client may send its next request
  };
  std::mutex mutex;
  std::deque<std::string> events;
  std::deque<Directed> directed;
  bool stop_requested = false;
  io::UniqueFd wake_fd;

  void wake() {
    const std::uint64_t one = 1;
    [[maybe_unused]] ssize_t n = ::write(wake_fd.get(), &one, sizeof(one));
  }
  void send(std::uint64_t client, std::string line, bool final) {
    {
      std::lock_guard lock(mutex);
      directed.push_back({client, std::move(line), final});
    }
    wake();
  }
};

struct Responder::State {
  std::shared_ptr<Server::Mailbox> mailbox;
  std::uint64_t client = 0;
  std::optional<std::int64_t> id;
  std::string cmd;
  std::mutex mutex;
  bool answered = false;
  std::atomic<bool> gone{false};  ///< the client disconnected

  /// True once: the caller sends the reply.
  bool settle() {
    std::lock_guard lock(mutex);
    return !std::exchange(answered, true);
  }
  ~State() {
    if (settle()) {
      mailbox->send(client,
                    error_line(id, Code::kFailed,
                               fmt::format("{}: guised dropped the request without answering "
                                           "(it is stopping?)", cmd)),
                    true);
    }
  }
};

void Responder::progress(const nlohmann::json& data) const {
  {
    std::lock_guard lock(state_->mutex);
    if (state_->answered) return;
  }
  nlohmann::json d = data.is_object() ? data : nlohmann::json::object();
  d["id"] = state_->id ? nlohmann::json(*state_->id) : nlohmann::json(nullptr);
  d["cmd"] = state_->cmd;
  state_->mailbox->send(state_->client, event_line("progress", d), false);
}

bool Responder::client_gone() const { return state_->gone.load(); }

void Responder::reply(const Result<nlohmann::json>& result) const {
  if (!state_->settle()) return;
  state_->mailbox->send(state_->client,
                        result ? result_line(state_->id, *result)
                               : error_line(state_->id, code_for(result.error().code),
                                            result.error().message),
                        true);
}

std::filesystem::path default_socket_path() {
  if (const char* x = std::getenv("XDG_RUNTIME_DIR"); x && *x) {
    return std::filesystem::path(x) / "guise/control.sock";
  }
  return std::filesystem::path(fmt::format("/run/user/{}", getuid())) / "guise/control.sock";
}

Server::Server(std::filesystem::path path, bool owns_path, io::UniqueFd listen_fd,
               std::shared_ptr<Mailbox> mailbox, AsyncHandler handler, std::string version,
               ServerLimits limits)
    : path_(std::move(path)),
      owns_path_(owns_path),
      listen_fd_(std::move(listen_fd)),
      mailbox_(std::move(mailbox)),
      handler_(std::move(handler)),
      version_(std::move(version)),
      limits_(limits) {}

Server::~Server() {
  // An adopted socket's file is systemd's: it keeps listening on it while guised is down.
  if (!owns_path_) return;
  // Remove our socket file, but only if it is still ours: another daemon (or anyone) may
  // have put its own socket there since, and that one is not ours to delete.
  if (check_socket_file()) ::unlink(path_.c_str());
}

Result<void> Server::check_socket_file() const {
  if (!owns_path_) return {};
  struct stat now {};
  if (::lstat(path_.c_str(), &now) != 0) {
    return make_error(Errc::kNotFound,
                      fmt::format("{}: the control socket was removed ({}); clients cannot reach "
                                  "this guised there any more: restart guised to bind it again",
                                  path_.string(), std::strerror(errno)));
  }
  if (now.st_dev != bound_dev_ || now.st_ino != bound_ino_) {
    return make_error(Errc::kBusy,
                      fmt::format("{}: the control socket was replaced by another {}; clients "
                                  "reach that one, not this guised; it is left alone (also at "
                                  "exit): stop whoever put it there, then restart guised",
                                  path_.string(), S_ISSOCK(now.st_mode) ? "socket" : "file"));
  }
  return {};
}

AsyncHandler Server::wrap(Handler handler) {
  return [h = std::move(handler)](const Request& r,
                                  const Responder&) -> std::optional<Result<nlohmann::json>> {
    return h(r);
  };
}

void Server::watch_socket_file() {
  if (!owns_path_) return;
  struct stat st {};
  if (::lstat(path_.c_str(), &st) == 0) {
    bound_dev_ = st.st_dev;
    bound_ino_ = st.st_ino;
  }
  // Removing or replacing the file shows as a delete, a move or a create in its folder.
  io::UniqueFd fd(::inotify_init1(IN_NONBLOCK | IN_CLOEXEC));
  const std::string dir = path_.parent_path().empty() ? "." : path_.parent_path().string();
  if (!fd || ::inotify_add_watch(fd.get(), dir.c_str(),
                                 IN_DELETE | IN_MOVED_FROM | IN_MOVED_TO | IN_CREATE |
                                     IN_DELETE_SELF | IN_MOVE_SELF) < 0) {
    spdlog::debug("control: cannot watch {} ({}); a removed socket file is noticed at exit only",
                  dir, std::strerror(errno));
    return;
  }
  watch_fd_ = std::move(fd);
}

void Server::on_socket_dir_event() {
  alignas(inotify_event) char buf[4096];
  while (::read(watch_fd_.get(), buf, sizeof(buf)) > 0) {
  }
  // Said once per change: removed, replaced, back again.
  auto ok = check_socket_file();
  std::string problem = ok ? std::string() : ok.error().message;
  if (problem == socket_problem_) return;
  if (problem.empty()) {
    spdlog::info("control: {} is this guised's socket again", path_.string());
  } else {
    spdlog::warn("control: {}", problem);
  }
  socket_problem_ = std::move(problem);
}

Result<std::unique_ptr<Server>> Server::create(const std::filesystem::path& path, Handler handler,
                                               std::string version, ServerLimits limits) {
  return create(path, wrap(std::move(handler)), std::move(version), limits);
}

Result<std::unique_ptr<Server>> Server::adopt(io::UniqueFd listen_fd, Handler handler,
                                              std::string version, ServerLimits limits) {
  return adopt(std::move(listen_fd), wrap(std::move(handler)), std::move(version), limits);
}

Result<std::unique_ptr<Server>> Server::create(const std::filesystem::path& path,
                                               AsyncHandler handler, std::string version,
                                               ServerLimits limits) {
  // A relative path would depend on the daemon's working folder (systemd starts it in /),
  // and its parent_path() is empty: no folder can be made for it.
  if (!path.is_absolute()) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("control socket '{}' is a relative path: give an absolute one, "
                                  "e.g. {}", path.string(), default_socket_path().string()));
  }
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
  auto mailbox = std::make_shared<Mailbox>();
  mailbox->wake_fd.reset(::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC));
  if (!mailbox->wake_fd) {
    return make_error(Errc::kIo, fmt::format("eventfd(): {}", std::strerror(errno)));
  }
  std::unique_ptr<Server> server(new Server(path, true, std::move(fd), std::move(mailbox),
                                            std::move(handler), std::move(version), limits));
  server->watch_socket_file();
  return server;
}

Result<std::unique_ptr<Server>> Server::adopt(io::UniqueFd listen_fd, AsyncHandler handler,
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
  auto mailbox = std::make_shared<Mailbox>();
  mailbox->wake_fd.reset(::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC));
  if (!mailbox->wake_fd) {
    return make_error(Errc::kIo, fmt::format("eventfd(): {}", std::strerror(errno)));
  }
  std::filesystem::path path = bound_path(listen_fd.get());
  return std::unique_ptr<Server>(new Server(std::move(path), false, std::move(listen_fd),
                                            std::move(mailbox), std::move(handler),
                                            std::move(version), limits));
}

void Server::stop() {
  {
    std::lock_guard lock(mailbox_->mutex);
    mailbox_->stop_requested = true;
  }
  mailbox_->wake();
}

void Server::post_event(std::string_view event, const nlohmann::json& data) {
  {
    std::lock_guard lock(mailbox_->mutex);
    if (mailbox_->events.size() >= kMaxPendingEvents) mailbox_->events.pop_front();
    mailbox_->events.push_back(event_line(event, data));
  }
  mailbox_->wake();
}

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
    c->id = next_client_id_++;
    c->fd = std::move(fd);
    queue(*c, greeting_line(version_));
    clients_.push_back(std::move(c));
    client_count_.store(clients_.size(), std::memory_order_relaxed);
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
  if (find_command(req.cmd)->server) {  // check_request() found it
    // The table's commands about the connection itself: answered here, in order.
    if (req.cmd == "subscribe") {
      c.subscribed = true;
      queue(c, result_line(req.id, {{"subscribed", true}}));
    } else {  // commands
      nlohmann::json list = nlohmann::json::array();
      for (const auto& spec : command_table()) {
        list.push_back({{"name", spec.name}, {"usage", spec.usage}, {"help", spec.help}});
      }
      queue(c, result_line(req.id, list));
    }
    return;
  }
  auto state = std::make_shared<Responder::State>();
  state->mailbox = mailbox_;
  state->client = c.id;
  state->id = req.id;
  state->cmd = req.cmd;
  auto result = handler_(req, Responder(state));
  if (!result) {  // answered later, through the Responder
    c.awaiting = true;
    c.awaited = state;
    return;
  }
  state->settle();  // copies the handler kept must not answer a second time
  if (*result) {
    queue(c, result_line(req.id, **result));
  } else {
    queue(c, error_line(req.id, code_for(result->error().code), result->error().message));
  }
}

void Server::read_client(Client& c) {
  char buf[8192];
  // Stops reading while a request waits for its reply: the kernel's buffer holds the rest.
  while (!c.awaiting) {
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
    process_input(c);
    if (!c.fd) return;
    // What follows the last complete line is one request still arriving.
    const std::size_t nl = c.in.rfind('\n');
    if (c.in.size() - (nl == std::string::npos ? 0 : nl + 1) > kMaxRequestBytes) {
      queue(c, error_line(std::nullopt, Code::kTooLarge,
                          fmt::format("request over the {} byte limit; connection closed",
                                      kMaxRequestBytes)));
      c.in.clear();
      c.closing = true;
      break;
    }
  }
  if (c.closing) process_input(c);
}

void Server::process_input(Client& c) {
  std::size_t start = 0;
  while (c.fd && !c.awaiting) {
    const std::size_t nl = c.in.find('\n', start);
    if (nl == std::string::npos) {
      if (c.closing && start < c.in.size()) {  // a last line without '\n'
        const std::string last = c.in.substr(start);
        start = c.in.size();
        handle_line(c, last);
      }
      break;
    }
    const std::string line = c.in.substr(start, nl - start);
    start = nl + 1;
    handle_line(c, line);
  }
  c.in.erase(0, std::min(start, c.in.size()));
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
  if (c.closing && c.out.empty() && !c.awaiting && c.in.empty()) c.fd.reset();
}

void Server::run() {
  std::vector<pollfd> fds;
  for (;;) {
    {
      std::deque<std::string> events;
      std::deque<Mailbox::Directed> directed;
      {
        std::lock_guard lock(mailbox_->mutex);
        if (mailbox_->stop_requested) return;
        events.swap(mailbox_->events);
        directed.swap(mailbox_->directed);
      }
      for (auto& d : directed) {
        auto it = std::find_if(clients_.begin(), clients_.end(),
                               [&](const auto& c) { return c->id == d.client; });
        if (it == clients_.end() || !(*it)->fd) continue;  // gone: nobody to tell
        Client& c = **it;
        queue(c, d.line);
        if (d.final && c.fd) {
          c.awaiting = false;
          c.awaited.reset();
          process_input(c);  // requests that arrived meanwhile, in order
        }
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
    for (auto& c : clients_) {
      if (auto awaited = c->awaited.lock(); awaited && !c->fd) awaited->gone.store(true);
    }
    std::erase_if(clients_, [](const auto& c) { return !c->fd; });
    client_count_.store(clients_.size(), std::memory_order_relaxed);

    fds.clear();
    fds.push_back({listen_fd_.get(), POLLIN, 0});
    fds.push_back({mailbox_->wake_fd.get(), POLLIN, 0});
    fds.push_back({watch_fd_ ? watch_fd_.get() : -1, POLLIN, 0});
    constexpr std::size_t kFirstClient = 3;
    for (auto& c : clients_) {
      const bool want_input = !c->closing && !c->awaiting;
      fds.push_back({c->fd.get(),
                     static_cast<short>((want_input ? POLLIN : 0) | (c->out.empty() ? 0 : POLLOUT)),
                     0});
    }
    if (::poll(fds.data(), fds.size(), -1) < 0) {
      if (errno == EINTR) continue;
      spdlog::error("control: poll failed: {}", std::strerror(errno));
      return;
    }
    if (fds[1].revents & POLLIN) {
      std::uint64_t v;
      [[maybe_unused]] ssize_t n = ::read(mailbox_->wake_fd.get(), &v, sizeof(v));
    }
    if (fds[2].revents & POLLIN) on_socket_dir_event();
    // Clients first (indices match clients_), then new connections.
    for (std::size_t i = 0; i < clients_.size(); ++i) {
      Client& c = *clients_[i];
      const short re = fds[i + kFirstClient].revents;
      if (!c.fd) continue;
      if (c.awaiting && (re & (POLLHUP | POLLERR))) {
        c.fd.reset();  // gone for good: its reply has nowhere to go
        continue;
      }
      if (re & (POLLIN | POLLHUP | POLLERR)) read_client(c);
      if (c.fd && (re & POLLOUT)) write_client(c);
    }
    if (fds[0].revents & POLLIN) accept_clients();
  }
}

}  // namespace guise::ipc
