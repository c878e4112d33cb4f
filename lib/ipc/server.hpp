#pragma once

#include <atomic>
#include <sys/types.h>

#include <cstdint>
#include <deque>
#include <filesystem>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/result.hpp"
#include "io/fd.hpp"
#include "ipc/protocol.hpp"

namespace guise::ipc {

/// \brief Answers requests. Called on the server's thread, one request at a time.
using Handler = std::function<Result<nlohmann::json>(const Request&)>;

/// \brief The way to answer one request later, from any thread.
///
/// A handler that cannot answer at once (a slow command: it must not hold the server's
/// thread, which serves every client) keeps a copy, returns std::nullopt and answers
/// through reply() when done; meanwhile progress() sends `progress` events to the client
/// that asked. Copyable; the first reply() counts, later ones are ignored. When the last
/// copy goes unanswered, the client gets a `failed` error: a request never hangs. A reply
/// for a client that has disconnected is dropped.
class Responder {
 public:
  /// \brief Sends `{"event":"progress","data":{"id":ID,"cmd":CMD,...data}}` to the client
  /// that sent the request (subscribed or not). \p data must be an object.
  void progress(const nlohmann::json& data) const;
  /// \brief Sends the reply (a result or an error, as a handler's return value would be).
  void reply(const Result<nlohmann::json>& result) const;
  /// \brief True once the client that sent the request has disconnected (its user pressed
  /// Ctrl-C): a long job may stop, since nobody reads its reply. Any thread.
  bool client_gone() const;

  struct State;  ///< shared by the copies (server.cpp)
  explicit Responder(std::shared_ptr<State> state) : state_(std::move(state)) {}

 private:
  std::shared_ptr<State> state_;
};

/// \brief A handler that may answer later: it returns the reply, or std::nullopt after
/// keeping \p later to answer through it. While a request of a client waits for its reply,
/// the server reads no further requests from that client (replies on one connection come in
/// request order); other clients are served meanwhile.
using AsyncHandler =
    std::function<std::optional<Result<nlohmann::json>>(const Request&, const Responder& later)>;

/// \brief Limits of the control socket.
struct ServerLimits {
  std::size_t max_clients = 32;
  /// A client whose unread replies and events exceed this is disconnected: a client that
  /// stops reading never stalls the daemon or other clients.
  std::size_t max_pending_output = 1024 * 1024;
};

/// \brief The control socket: a Unix stream socket speaking protocol v1 (docs/ipc.md).
///
/// Single-threaded and non-blocking: run() polls the listening socket, every client and a
/// wake-up eventfd. post_event() and Responder may be used from any thread. Peers are checked
/// with SO_PEERCRED: only the daemon's own uid and root may connect.
///
/// The socket file a server bound is watched (inotify on its folder): when it is removed or
/// replaced by another file while the server runs, that is logged once (clients can no
/// longer reach this server there), and at exit the server removes the path only if it is
/// still the socket it bound.
class Server {
 public:
  /// \brief Binds \p socket_path (its directory is created 0700, the socket is 0600).
  ///
  /// A live daemon on the same path is an error (kBusy) naming the path; a stale socket
  /// file left by a crashed daemon (nobody accepts on it) is replaced.
  static Result<std::unique_ptr<Server>> create(const std::filesystem::path& socket_path,
                                                AsyncHandler handler, std::string daemon_version,
                                                ServerLimits limits = {});
  static Result<std::unique_ptr<Server>> create(const std::filesystem::path& socket_path,
                                                Handler handler, std::string daemon_version,
                                                ServerLimits limits = {});
  /// \brief Serves on \p listen_fd, a listening AF_UNIX stream socket bound by someone else
  /// (systemd socket activation: see take_activation_socket() in ipc/activation.hpp).
  ///
  /// The socket file belongs to whoever bound it: the server neither replaces, chmods nor
  /// removes it, so clients that connect while guised restarts are queued by systemd instead
  /// of finding no socket. Peers are checked with SO_PEERCRED exactly as for create(). Anything
  /// but a listening AF_UNIX SOCK_STREAM socket is an error (kInvalidArgument) saying what
  /// \p listen_fd is.
  static Result<std::unique_ptr<Server>> adopt(io::UniqueFd listen_fd, AsyncHandler handler,
                                               std::string daemon_version, ServerLimits limits = {});
  static Result<std::unique_ptr<Server>> adopt(io::UniqueFd listen_fd, Handler handler,
                                               std::string daemon_version, ServerLimits limits = {});
  ~Server();

  /// \brief Serves until stop(); returns when stopped.
  void run();
  /// \brief Makes run() return (any thread).
  void stop();
  /// \brief Sends an event line to every subscribed client (any thread).
  void post_event(std::string_view event, const nlohmann::json& data);

  /// \brief How many clients are connected (any thread; run() updates it).
  std::size_t client_count() const { return client_count_.load(std::memory_order_relaxed); }
  /// \brief The socket's path; for an adopted socket the path it is bound to (empty when
  /// it has none, e.g. an abstract socket).
  const std::filesystem::path& path() const { return path_; }
  /// \brief True when the socket came from adopt(): its file is not ours to remove.
  bool adopted() const { return !owns_path_; }
  /// \brief Ok while path() is still the socket this server bound; otherwise an error
  /// (kNotFound: removed, kBusy: replaced by another file) naming the path. Always ok for
  /// an adopted socket (its file is the activator's). Any thread.
  Result<void> check_socket_file() const;

  /// \brief What Responder and post_event() hand to the server's thread (server.cpp).
  struct Mailbox;

 private:
  struct Client {
    std::uint64_t id = 0;  ///< names the client in Responder replies (never reused)
    io::UniqueFd fd;
    std::string in;
    std::string out;
    bool subscribed = false;
    bool closing = false;   ///< flush what is queued, then close
    bool awaiting = false;  ///< a request of this client waits for its Responder's reply
    std::weak_ptr<Responder::State> awaited;  ///< that request's, told when the client goes
  };
  Server(std::filesystem::path path, bool owns_path, io::UniqueFd listen_fd,
         std::shared_ptr<Mailbox> mailbox, AsyncHandler handler, std::string version,
         ServerLimits limits);
  static AsyncHandler wrap(Handler handler);
  void accept_clients();
  void read_client(Client& c);
  void process_input(Client& c);
  void write_client(Client& c);
  void handle_line(Client& c, std::string_view line);
  void queue(Client& c, const std::string& line);
  void watch_socket_file();
  void on_socket_dir_event();

  std::filesystem::path path_;
  bool owns_path_ = true;  ///< we bound path_ and remove it when done
  dev_t bound_dev_ = 0;    ///< the socket file we bound (stat() right after bind())
  ino_t bound_ino_ = 0;
  io::UniqueFd listen_fd_;
  io::UniqueFd watch_fd_;  ///< inotify on path_'s folder; invalid when not watched
  std::string socket_problem_;  ///< what check_socket_file() said last (logged on change)
  std::shared_ptr<Mailbox> mailbox_;
  AsyncHandler handler_;
  std::string version_;
  ServerLimits limits_;
  std::vector<std::unique_ptr<Client>> clients_;  ///< run()'s thread only
  std::atomic<std::size_t> client_count_{0};      ///< clients_.size(), for other threads
  std::uint64_t next_client_id_ = 1;
};

/// \brief $XDG_RUNTIME_DIR/guise/control.sock (or /run/user/UID/... when unset).
std::filesystem::path default_socket_path();

}  // namespace guise::ipc
