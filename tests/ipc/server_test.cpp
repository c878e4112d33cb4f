#include "ipc/server.hpp"

#include <fcntl.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <condition_variable>
#include <cstring>
#include <mutex>
#include <fstream>
#include <thread>

#include <gtest/gtest.h>

#include "ipc/client.hpp"
#include "support/data.hpp"

namespace guise::ipc {
namespace {

using namespace std::chrono_literals;

/// A real server on a temporary socket, served by its own thread.
class ServerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    path_ = test::temp_dir("ipc") / "run/control.sock";
    auto s = Server::create(path_, [this](const Request& r) { return handle(r); }, "test");
    ASSERT_TRUE(s.ok()) << s.error().message;
    server_ = std::move(*s);
    thread_ = std::thread([this] { server_->run(); });
  }
  void TearDown() override {
    if (server_) server_->stop();
    if (thread_.joinable()) thread_.join();
  }
  Result<nlohmann::json> handle(const Request& r) {
    {
      std::lock_guard lock(seen_mutex_);
      seen_.push_back(r.cmd);
    }
    if (r.cmd == "ping") return nlohmann::json{{"pong", true}};
    if (r.cmd == "get") return make_error(Errc::kNotFound, "no live setting '" + r.args[0] + "'");
    return nlohmann::json::object();
  }
  Client connect() {
    auto c = Client::connect(path_);
    EXPECT_TRUE(c.ok()) << (c.ok() ? "" : c.error().message);
    return std::move(*c);
  }
  std::vector<std::string> seen() {
    std::lock_guard lock(seen_mutex_);
    return seen_;
  }
  std::filesystem::path path_;
  std::unique_ptr<Server> server_;
  std::thread thread_;
  std::mutex seen_mutex_;
  std::vector<std::string> seen_;  // the commands the handler was given
};

// The table says who answers: the server itself for its `server` entries, the handler for
// every other one.
TEST_F(ServerTest, TheTableSaysWhoAnswersACommand) {
  auto c = connect();
  std::vector<std::string> to_handler;
  for (const auto& spec : command_table()) {
    std::vector<std::string> args(spec.min_args, "x");
    auto r = c.call(std::string(spec.name), args);
    ASSERT_TRUE(r.ok()) << spec.name << ": " << r.error().message;
    if (!spec.server) to_handler.emplace_back(spec.name);
  }
  EXPECT_EQ(seen(), to_handler);
  EXPECT_GE(to_handler.size(), 10u);
  EXPECT_LT(to_handler.size(), command_table().size()) << "subscribe and commands are the server's";
}

TEST_F(ServerTest, GreetsAnswersAndMapsErrors) {
  auto c = connect();
  EXPECT_EQ(c.greeting()["protocol"], kProtocolVersion);
  auto pong = c.call("ping");
  ASSERT_TRUE(pong.ok());
  EXPECT_TRUE(pong->ok);
  auto err = c.call("get", {"nope"});
  ASSERT_TRUE(err.ok());
  EXPECT_FALSE(err->ok);
  EXPECT_EQ(err->error_code, "not-found");
  auto unknown = c.call("frobnicate");
  EXPECT_EQ(unknown->error_code, "unknown-command");
}

TEST_F(ServerTest, SocketAndFolderArePrivate) {
  struct stat st {};
  ASSERT_EQ(::stat(path_.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600u);
  ASSERT_EQ(::stat(path_.parent_path().c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0700u);
}

TEST_F(ServerTest, GarbageAndOversizedRequestsAreAnsweredAndTheServerGoesOn) {
  auto c = connect();
  ASSERT_TRUE(c.send_raw(std::string("\x01\x02 not json\n", 12)).ok());
  auto reply = c.read_json(5s);
  ASSERT_TRUE(reply.ok());
  EXPECT_EQ((*reply)["error"]["code"], "bad-request");
  auto big = connect();
  ASSERT_TRUE(big.send_raw(std::string(kMaxRequestBytes + 100, 'a')).ok());
  auto too_large = big.read_json(5s);
  ASSERT_TRUE(too_large.ok());
  EXPECT_EQ((*too_large)["error"]["code"], "too-large");
  EXPECT_TRUE(c.call("ping")->ok) << "other clients are unaffected";
}

TEST_F(ServerTest, ServesSixteenClientsAtOnce) {
  std::vector<Client> clients;
  for (int i = 0; i < 16; ++i) clients.push_back(connect());
  for (auto& c : clients) EXPECT_TRUE(c.call("ping")->ok);
}

TEST_F(ServerTest, AClientThatStopsReadingIsDroppedWithoutStallingOthers) {
  // A subscriber that never reads: events pile up until it is disconnected.
  auto slow = connect();
  ASSERT_TRUE(slow.call("subscribe")->ok);
  auto fast = connect();
  const std::string payload(4096, 'e');
  for (int i = 0; i < 2000; ++i) {
    server_->post_event("flood", {{"pad", payload}});
    if (i % 200 == 0) {
      ASSERT_TRUE(fast.call("ping", {}, 5s)->ok) << "round " << i;
    }
  }
  EXPECT_TRUE(fast.call("ping", {}, 5s)->ok);
  EXPECT_LE(server_->client_count(), 2u);
}

TEST_F(ServerTest, SubscribersReceiveEvents) {
  auto c = connect();
  ASSERT_TRUE(c.call("subscribe")->ok);
  server_->post_event("avatar-changed", {{"avatar", "robot"}});
  auto e = c.next_event(5s);
  ASSERT_TRUE(e.ok());
  EXPECT_EQ((*e)["event"], "avatar-changed");
  EXPECT_EQ((*e)["data"]["avatar"], "robot");
}

TEST_F(ServerTest, ASecondServerOnTheSameSocketIsRefused) {
  auto second = Server::create(path_, [](const Request&) { return nlohmann::json{}; }, "test");
  ASSERT_FALSE(second.ok());
  EXPECT_EQ(second.error().code, Errc::kBusy);
  EXPECT_NE(second.error().message.find("another guised is already running"), std::string::npos);
}

TEST_F(ServerTest, OtherUsersAreRefused) {
  if (::getuid() != 0) GTEST_SKIP() << "needs root to connect as another uid";
  // The 0700 folder already keeps other users out; open it up to reach the second line
  // of defence, the SO_PEERCRED check.
  ASSERT_EQ(::chmod(path_.parent_path().c_str(), 0755), 0);
  ASSERT_EQ(::chmod(path_.parent_path().parent_path().c_str(), 0755), 0);
  ASSERT_EQ(::chmod(path_.c_str(), 0666), 0);
  const pid_t pid = ::fork();
  if (pid == 0) {
    if (::setuid(65534) != 0) _exit(10);
    auto c = Client::connect(path_);
    // The server answers with a permission error instead of a greeting.
    _exit(!c.ok() && c.error().message.find("only the user running guised") != std::string::npos ? 0 : 11);
  }
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0);
}

TEST(ServerStale, AStaleSocketFileIsReplaced) {
  const auto path = test::temp_dir("stale") / "control.sock";
  {  // A socket file nobody listens on, as a crashed daemon leaves behind.
    int fd = ::socket(AF_UNIX, SOCK_STREAM, 0);
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    std::strcpy(addr.sun_path, path.c_str());
    ASSERT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)), 0);
    ::close(fd);
  }
  ASSERT_TRUE(std::filesystem::exists(path));
  auto s = Server::create(path, [](const Request&) { return nlohmann::json{}; }, "test");
  ASSERT_TRUE(s.ok()) << s.error().message;
}

TEST(ServerFolder, AnExistingFolderKeepsItsPermissions) {
  const auto dir = test::temp_dir("shared");
  ASSERT_EQ(::chmod(dir.c_str(), 01777), 0);
  auto s = Server::create(dir / "control.sock", [](const Request&) { return nlohmann::json{}; }, "test");
  ASSERT_TRUE(s.ok()) << s.error().message;
  struct stat st {};
  ASSERT_EQ(::stat(dir.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 07777, 01777u) << "a socket in /tmp must not make /tmp private";
}

TEST(ServerFolder, ARelativePathIsRefusedWithWhatToDo) {
  // Said '"": cannot create the socket directory' (the parent of "rel.sock" is empty).
  auto s = Server::create("rel.sock", [](const Request&) { return nlohmann::json{}; }, "test");
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().code, Errc::kInvalidArgument);
  EXPECT_NE(s.error().message.find("control socket 'rel.sock' is a relative path: give an "
                                   "absolute one"),
            std::string::npos)
      << s.error().message;
  EXPECT_FALSE(std::filesystem::exists("rel.sock"));
}

TEST(ServerStale, ARegularFileInTheWayIsNotDeleted) {
  const auto path = test::temp_dir("file") / "control.sock";
  { std::ofstream(path) << "precious"; }
  auto s = Server::create(path, [](const Request&) { return nlohmann::json{}; }, "test");
  ASSERT_FALSE(s.ok());
  EXPECT_TRUE(std::filesystem::exists(path));
}

/// A server whose `avatar.import` answers later, through a Responder handed to the test.
class DeferredServerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    path_ = test::temp_dir("ipc-deferred") / "control.sock";
    auto s = Server::create(
        path_,
        [this](const Request& r, const Responder& later) -> std::optional<Result<nlohmann::json>> {
          if (r.cmd == "ping") return nlohmann::json{{"pong", true}};
          if (r.cmd != "avatar.import") return nlohmann::json::object();
          std::lock_guard lock(mutex_);
          if (r.args[0] != "drop") kept_.push_back(later);
          cv_.notify_all();
          return std::nullopt;
        },
        "test");
    ASSERT_TRUE(s.ok()) << s.error().message;
    server_ = std::move(*s);
    thread_ = std::thread([this] { server_->run(); });
  }
  void TearDown() override {
    server_->stop();
    thread_.join();
  }
  /// The Responder of the \p n-th deferred request (waits for it to arrive).
  Responder kept(std::size_t n) {
    std::unique_lock lock(mutex_);
    EXPECT_TRUE(cv_.wait_for(lock, 10s, [&] { return kept_.size() > n; }));
    return kept_.at(n);
  }
  Client connect() {
    auto c = Client::connect(path_);
    EXPECT_TRUE(c.ok()) << (c.ok() ? "" : c.error().message);
    return std::move(*c);
  }
  std::filesystem::path path_;
  std::unique_ptr<Server> server_;
  std::thread thread_;
  std::mutex mutex_;
  std::condition_variable cv_;
  std::vector<Responder> kept_;
};

TEST_F(DeferredServerTest, ASlowRequestHoldsOnlyItsOwnConnection) {
  auto slow = connect();
  // Two requests at once: the second must wait for the first one's reply.
  ASSERT_TRUE(slow.send_raw("{\"id\":7,\"cmd\":\"avatar.import\",\"args\":[\"big.png\"]}\n"
                            "{\"id\":8,\"cmd\":\"ping\"}\n").ok());
  Responder later = kept(0);
  auto other = connect();
  auto pong = other.call("ping", {}, 5s);
  ASSERT_TRUE(pong.ok()) << "another client waits for a slow request: " << pong.error().message;
  EXPECT_TRUE(pong->ok);

  later.progress({{"stage", "annotating"}});
  auto progress = slow.read_json(5s);
  ASSERT_TRUE(progress.ok()) << progress.error().message;
  EXPECT_EQ((*progress)["event"], "progress");
  EXPECT_EQ((*progress)["data"]["id"], 7);
  EXPECT_EQ((*progress)["data"]["cmd"], "avatar.import");
  EXPECT_EQ((*progress)["data"]["stage"], "annotating");

  later.reply(nlohmann::json{{"imported", "big"}});
  later.reply(make_error(Errc::kIo, "a second answer is ignored"));
  auto first = slow.read_json(5s);
  ASSERT_TRUE(first.ok());
  EXPECT_EQ((*first)["id"], 7) << "replies on one connection come in request order";
  EXPECT_EQ((*first)["result"]["imported"], "big");
  auto second = slow.read_json(5s);
  ASSERT_TRUE(second.ok());
  EXPECT_EQ((*second)["id"], 8);
  EXPECT_EQ((*second)["result"]["pong"], true);
}

TEST_F(DeferredServerTest, ClientCallSeesProgressAndTheReply) {
  std::vector<std::string> stages;
  std::thread answer([&] {
    Responder later = kept(0);
    later.progress({{"stage", "reading"}});
    later.progress({{"stage", "annotating"}});
    later.reply(make_error(Errc::kNotFound, "big.png: no such file"));
  });
  auto c = connect();
  auto reply = c.call("avatar.import", {"big.png"}, 10s,
                      [&](const nlohmann::json& d) { stages.push_back(d.value("stage", "")); });
  answer.join();
  ASSERT_TRUE(reply.ok()) << reply.error().message;
  EXPECT_FALSE(reply->ok);
  EXPECT_EQ(reply->error_code, "not-found");
  EXPECT_EQ(stages, (std::vector<std::string>{"reading", "annotating"}));
  EXPECT_FALSE(c.next_event(0ms).ok()) << "progress is not kept as a subscription event";
}

TEST_F(DeferredServerTest, ARequestDroppedUnansweredGetsAnError) {
  auto c = connect();
  auto reply = c.call("avatar.import", {"drop"}, 5s);
  ASSERT_TRUE(reply.ok()) << reply.error().message;
  EXPECT_FALSE(reply->ok);
  EXPECT_EQ(reply->error_code, "failed");
  EXPECT_TRUE(c.call("ping", {}, 5s)->ok) << "the connection goes on";
}

TEST_F(DeferredServerTest, AReplyToAClientThatLeftIsDropped) {
  {
    auto c = connect();
    ASSERT_TRUE(c.send_raw("{\"id\":1,\"cmd\":\"avatar.import\",\"args\":[\"x\"]}\n").ok());
    kept(0);
  }  // disconnects while its request is pending
  kept(0).progress({{"stage", "late"}});
  kept(0).reply(nlohmann::json{{"imported", "x"}});
  auto other = connect();
  EXPECT_TRUE(other.call("ping", {}, 5s)->ok);
}

TEST(ServerSocketFile, AReplacedSocketIsDetectedAndNotRemovedAtExit) {
  const auto path = test::temp_dir("replaced") / "control.sock";
  auto s = Server::create(path, [](const Request&) { return nlohmann::json{}; }, "test");
  ASSERT_TRUE(s.ok()) << s.error().message;
  EXPECT_TRUE((*s)->check_socket_file().ok());
  // Someone else (a second daemon started by hand, a test) takes the path over.
  ASSERT_EQ(::unlink(path.c_str()), 0);
  auto gone = (*s)->check_socket_file();
  ASSERT_FALSE(gone.ok());
  EXPECT_EQ(gone.error().code, Errc::kNotFound);
  EXPECT_NE(gone.error().message.find(path.string()), std::string::npos) << gone.error().message;
  io::UniqueFd theirs(::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0));
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::strcpy(addr.sun_path, path.c_str());
  ASSERT_EQ(::bind(theirs.get(), reinterpret_cast<sockaddr*>(&addr), sizeof(addr)), 0);
  ASSERT_EQ(::listen(theirs.get(), 4), 0);
  auto replaced = (*s)->check_socket_file();
  ASSERT_FALSE(replaced.ok());
  EXPECT_EQ(replaced.error().code, Errc::kBusy);
  EXPECT_NE(replaced.error().message.find("replaced by another socket"), std::string::npos)
      << replaced.error().message;
  s->reset();
  struct stat st {};
  ASSERT_EQ(::lstat(path.c_str(), &st), 0) << "the server removed a socket that is not its own";
  io::UniqueFd probe(::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0));
  EXPECT_EQ(::connect(probe.get(), reinterpret_cast<sockaddr*>(&addr), sizeof(addr)), 0);
}

TEST(ServerSocketFile, ItsOwnSocketIsRemovedAtExit) {
  const auto path = test::temp_dir("own") / "control.sock";
  auto s = Server::create(path, [](const Request&) { return nlohmann::json{}; }, "test");
  ASSERT_TRUE(s.ok()) << s.error().message;
  s->reset();
  EXPECT_FALSE(std::filesystem::exists(path));
}

/// A listening socket bound the way systemd binds a socket unit's ListenStream=.
io::UniqueFd listening_socket(const std::filesystem::path& path, mode_t umask_bits) {
  io::UniqueFd fd(::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0));
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::strcpy(addr.sun_path, path.c_str());
  const mode_t old = ::umask(umask_bits);
  const int bound = ::bind(fd.get(), reinterpret_cast<sockaddr*>(&addr), sizeof(addr));
  ::umask(old);
  if (bound != 0 || ::listen(fd.get(), 16) != 0) return {};
  return fd;
}

Result<std::unique_ptr<Server>> adopt_fd(io::UniqueFd fd) {
  return Server::adopt(std::move(fd),
                       [](const Request& r) -> Result<nlohmann::json> {
                         if (r.cmd == "ping") return nlohmann::json{{"pong", true}};
                         return nlohmann::json::object();
                       },
                       "adopted-test");
}

TEST(ServerAdopt, ServesAnInheritedSocketAndLeavesItsFileAlone) {
  const auto path = test::temp_dir("adopt") / "control.sock";
  // 0644 on purpose: the server must not chmod a socket someone else created.
  auto fd = listening_socket(path, 0022);
  ASSERT_TRUE(fd) << std::strerror(errno);
  struct stat before {};
  ASSERT_EQ(::stat(path.c_str(), &before), 0);
  // The activator's own copy, as systemd keeps one while the daemon runs.
  io::UniqueFd activator_copy(::fcntl(fd.get(), F_DUPFD_CLOEXEC, 0));
  ASSERT_TRUE(activator_copy);

  auto s = adopt_fd(std::move(fd));
  ASSERT_TRUE(s.ok()) << s.error().message;
  EXPECT_TRUE((*s)->adopted());
  EXPECT_EQ((*s)->path(), path);
  std::thread t([&] { (*s)->run(); });
  {
    auto c = Client::connect(path);
    ASSERT_TRUE(c.ok()) << c.error().message;
    EXPECT_EQ(c->greeting()["protocol"], kProtocolVersion);
    EXPECT_EQ(c->greeting()["guise"], "adopted-test");
    auto pong = c->call("ping");
    ASSERT_TRUE(pong.ok());
    EXPECT_TRUE(pong->ok);
  }
  (*s)->stop();
  t.join();
  s->reset();  // the destructor is where a server removes the file it bound

  struct stat after {};
  ASSERT_EQ(::stat(path.c_str(), &after), 0) << "the activator's socket file was removed";
  EXPECT_TRUE(S_ISSOCK(after.st_mode));
  EXPECT_EQ(after.st_ino, before.st_ino) << "the file was replaced";
  EXPECT_EQ(after.st_mode & 0777, before.st_mode & 0777) << "the server chmod()ed it";
  EXPECT_EQ(before.st_mode & 0777, 0755u);
  // With the daemon gone the activator still listens: a new client is queued, not refused.
  io::UniqueFd probe(::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0));
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::strcpy(addr.sun_path, path.c_str());
  EXPECT_EQ(::connect(probe.get(), reinterpret_cast<sockaddr*>(&addr), sizeof(addr)), 0);
}

TEST(ServerAdopt, OtherUsersAreRefusedOnAnAdoptedSocket) {
  if (::getuid() != 0) GTEST_SKIP() << "needs root to connect as another uid";
  // A folder inside the test's own temporary folder: opening up dir.parent_path() must
  // never reach /tmp itself.
  const auto dir = test::temp_dir("adopt-peer") / "run";
  std::filesystem::create_directories(dir);
  ASSERT_EQ(::chmod(dir.c_str(), 0755), 0);
  ASSERT_EQ(::chmod(dir.parent_path().c_str(), 0755), 0);
  const auto path = dir / "control.sock";
  auto fd = listening_socket(path, 0);  // 0777: only SO_PEERCRED stands in the way
  ASSERT_TRUE(fd);
  auto s = adopt_fd(std::move(fd));
  ASSERT_TRUE(s.ok()) << s.error().message;
  std::thread t([&] { (*s)->run(); });
  const pid_t pid = ::fork();
  if (pid == 0) {
    if (::setuid(65534) != 0) _exit(10);
    auto c = Client::connect(path);
    _exit(!c.ok() && c.error().message.find("only the user running guised") != std::string::npos ? 0 : 11);
  }
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  (*s)->stop();
  t.join();
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0);
}

/// adopt() of \p fd fails with kInvalidArgument and a message containing \p what.
void expect_refused(io::UniqueFd fd, const std::string& what) {
  ASSERT_TRUE(fd) << std::strerror(errno);
  auto s = adopt_fd(std::move(fd));
  ASSERT_FALSE(s.ok()) << "accepted " << what;
  EXPECT_EQ(s.error().code, Errc::kInvalidArgument);
  EXPECT_NE(s.error().message.find(what), std::string::npos) << s.error().message;
  EXPECT_NE(s.error().message.find("not a listening AF_UNIX SOCK_STREAM socket"), std::string::npos)
      << s.error().message;
}

TEST(ServerAdopt, AnythingButAListeningUnixStreamSocketIsRefusedWithWhatItIs) {
  const auto dir = test::temp_dir("adopt-bad");
  { std::ofstream(dir / "file") << "x"; }
  expect_refused(io::UniqueFd(::open((dir / "file").c_str(), O_RDONLY | O_CLOEXEC)),
                 "a regular file (" + (dir / "file").string() + ")");
  expect_refused(io::UniqueFd(::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0)),
                 "an AF_UNIX SOCK_DGRAM socket");
  expect_refused(io::UniqueFd(::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0)),
                 "an AF_UNIX SOCK_STREAM socket that is not listening");
  io::UniqueFd tcp(::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0));
  sockaddr_in loopback{};
  loopback.sin_family = AF_INET;
  loopback.sin_addr.s_addr = htonl(INADDR_LOOPBACK);  // port 0: any free one, loopback only
  ASSERT_EQ(::bind(tcp.get(), reinterpret_cast<sockaddr*>(&loopback), sizeof(loopback)), 0);
  ASSERT_EQ(::listen(tcp.get(), 1), 0);
  expect_refused(std::move(tcp), "an AF_INET SOCK_STREAM socket listening");
  int pipe_fds[2];
  ASSERT_EQ(::pipe2(pipe_fds, O_CLOEXEC), 0);
  io::UniqueFd write_end(pipe_fds[1]);
  expect_refused(io::UniqueFd(pipe_fds[0]), "a pipe (FIFO)");
}

}  // namespace
}  // namespace guise::ipc
