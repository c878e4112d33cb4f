#include "ipc/server.hpp"

#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstring>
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
    if (r.cmd == "ping") return nlohmann::json{{"pong", true}};
    if (r.cmd == "get") return make_error(Errc::kNotFound, "no live setting '" + r.args[0] + "'");
    return nlohmann::json::object();
  }
  Client connect() {
    auto c = Client::connect(path_);
    EXPECT_TRUE(c.ok()) << (c.ok() ? "" : c.error().message);
    return std::move(*c);
  }
  std::filesystem::path path_;
  std::unique_ptr<Server> server_;
  std::thread thread_;
};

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

TEST(ServerStale, ARegularFileInTheWayIsNotDeleted) {
  const auto path = test::temp_dir("file") / "control.sock";
  { std::ofstream(path) << "precious"; }
  auto s = Server::create(path, [](const Request&) { return nlohmann::json{}; }, "test");
  ASSERT_FALSE(s.ok());
  EXPECT_TRUE(std::filesystem::exists(path));
}

}  // namespace
}  // namespace guise::ipc
