#pragma once

#include <sys/types.h>

#include <cstdint>
#include <deque>
#include <filesystem>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/result.hpp"
#include "io/fd.hpp"
#include "ipc/protocol.hpp"

namespace guise::ipc {

/// \brief Answers requests. Called on the server's thread, one request at a time.
using Handler = std::function<Result<nlohmann::json>(const Request&)>;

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
/// wake-up eventfd. post_event() may be called from any thread. Peers are checked with
/// SO_PEERCRED: only the daemon's own uid and root may connect.
class Server {
 public:
  /// \brief Binds \p socket_path (its directory is created 0700, the socket is 0600).
  ///
  /// A live daemon on the same path is an error (kBusy) naming the path; a stale socket
  /// file left by a crashed daemon (nobody accepts on it) is replaced.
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
  static Result<std::unique_ptr<Server>> adopt(io::UniqueFd listen_fd, Handler handler,
                                               std::string daemon_version, ServerLimits limits = {});
  ~Server();

  /// \brief Serves until stop(); returns when stopped.
  void run();
  /// \brief Makes run() return (any thread).
  void stop();
  /// \brief Sends an event line to every subscribed client (any thread).
  void post_event(std::string_view event, const nlohmann::json& data);

  std::size_t client_count() const;
  /// \brief The socket's path; for an adopted socket the path it is bound to (empty when
  /// it has none, e.g. an abstract socket).
  const std::filesystem::path& path() const { return path_; }
  /// \brief True when the socket came from adopt(): its file is not ours to remove.
  bool adopted() const { return !owns_path_; }

 private:
  struct Client {
    io::UniqueFd fd;
    std::string in;
    std::string out;
    bool subscribed = false;
    bool closing = false;  ///< flush what is queued, then close
  };
  Server(std::filesystem::path path, bool owns_path, io::UniqueFd listen_fd, io::UniqueFd wake_fd,
         Handler handler, std::string version, ServerLimits limits);
  void accept_clients();
  void read_client(Client& c);
  void write_client(Client& c);
  void handle_line(Client& c, std::string_view line);
  void queue(Client& c, const std::string& line);
  void wake();

  std::filesystem::path path_;
  bool owns_path_ = true;  ///< we bound path_ and remove it when done
  io::UniqueFd listen_fd_;
  io::UniqueFd wake_fd_;
  Handler handler_;
  std::string version_;
  ServerLimits limits_;
  std::vector<std::unique_ptr<Client>> clients_;
  mutable std::mutex events_mutex_;
  std::deque<std::string> events_;
  bool stop_requested_ = false;
};

/// \brief $XDG_RUNTIME_DIR/guise/control.sock (or /run/user/UID/... when unset).
std::filesystem::path default_socket_path();

}  // namespace guise::ipc
