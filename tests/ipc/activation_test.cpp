#include "ipc/activation.hpp"

#include <fcntl.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include "support/data.hpp"

namespace guise::ipc {
namespace {

constexpr int kFirstFd = 3;  // SD_LISTEN_FDS_START: where systemd puts what it passes
constexpr int kParkedFds = 100;  // where the test keeps descriptors it moves out of the way

io::UniqueFd listening_socket(const std::filesystem::path& path) {
  io::UniqueFd fd(::socket(AF_UNIX, SOCK_STREAM, 0));  // no CLOEXEC: as inherited
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::strcpy(addr.sun_path, path.c_str());
  if (::bind(fd.get(), reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) != 0 ||
      ::listen(fd.get(), 4) != 0) {
    return {};
  }
  return fd;
}

/// Puts descriptors at 3, 4, ... and LISTEN_* in the environment as systemd does for this
/// process, and puts back whatever the test runner had at those numbers afterwards.
class Activation {
 public:
  explicit Activation(std::vector<io::UniqueFd> fds, std::string listen_pid = "") {
    // Out of the way first: a new descriptor may itself be 3 or 4.
    std::vector<io::UniqueFd> high;
    for (auto& fd : fds) high.emplace_back(::fcntl(fd.get(), F_DUPFD_CLOEXEC, kParkedFds));
    const std::size_t n = fds.size();
    fds.clear();
    for (std::size_t i = 0; i < n; ++i) {
      const int target = kFirstFd + static_cast<int>(i);
      saved_.push_back(::fcntl(target, F_DUPFD_CLOEXEC, kParkedFds));  // -1: nothing there
      ::dup2(high[i].get(), target);  // dup2 clears FD_CLOEXEC on the copy, like exec'd fds
    }
    ::setenv("LISTEN_FDS", std::to_string(n).c_str(), 1);
    ::setenv("LISTEN_PID", listen_pid.empty() ? std::to_string(::getpid()).c_str() : listen_pid.c_str(), 1);
  }
  ~Activation() {
    for (std::size_t i = 0; i < saved_.size(); ++i) {
      const int target = kFirstFd + static_cast<int>(i);
      if (saved_[i] >= 0) {
        ::dup2(saved_[i], target);
        ::close(saved_[i]);
      } else {
        ::close(target);
      }
    }
    ::unsetenv("LISTEN_FDS");
    ::unsetenv("LISTEN_PID");
  }

 private:
  std::vector<int> saved_;
};

std::vector<io::UniqueFd> one(io::UniqueFd fd) {
  std::vector<io::UniqueFd> v;
  v.push_back(std::move(fd));
  return v;
}

bool env_cleared() { return !std::getenv("LISTEN_FDS") && !std::getenv("LISTEN_PID"); }

TEST(Activation, WithoutListenFdsThereIsNothingToTake) {
  ::unsetenv("LISTEN_FDS");
  ::unsetenv("LISTEN_PID");
  auto r = take_activation_socket();
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_FALSE(r->has_value());
}

TEST(Activation, TakesTheListeningSocketAndClearsTheEnvironment) {
  const auto path = test::temp_dir("act") / "control.sock";
  auto fd = listening_socket(path);
  ASSERT_TRUE(fd) << std::strerror(errno);
  Activation a(one(std::move(fd)));
  auto r = take_activation_socket();
  ASSERT_TRUE(r.ok()) << r.error().message;
  ASSERT_TRUE(r->has_value());
  const int taken = (*r)->get();
  EXPECT_EQ(taken, kFirstFd);
  EXPECT_EQ(bound_path(taken), path);
  EXPECT_TRUE(::fcntl(taken, F_GETFD) & FD_CLOEXEC) << "would leak into programs guised runs";
  EXPECT_TRUE(env_cleared());
  EXPECT_TRUE(check_listening_unix_socket(taken).ok());
  (*r)->release();  // ~Activation closes fd 3
}

TEST(Activation, VariablesForAnotherProcessAreIgnored) {
  const auto path = test::temp_dir("act-pid") / "control.sock";
  // The parent's LISTEN_PID: the variables were not meant for this process.
  Activation a(one(listening_socket(path)), std::to_string(::getppid()));
  auto r = take_activation_socket();
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_FALSE(r->has_value());
}

TEST(Activation, TwoDescriptorsAreRefusedNamingBoth) {
  const auto dir = test::temp_dir("act-two");
  std::vector<io::UniqueFd> fds;
  fds.push_back(listening_socket(dir / "a.sock"));
  fds.push_back(listening_socket(dir / "b.sock"));
  ASSERT_TRUE(fds[0] && fds[1]);
  Activation a(std::move(fds));
  auto r = take_activation_socket();
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, Errc::kInvalidArgument);
  const std::string& m = r.error().message;
  EXPECT_NE(m.find("passed 2 file descriptors (LISTEN_FDS=2"), std::string::npos) << m;
  EXPECT_NE(m.find("fd 3: an AF_UNIX SOCK_STREAM socket listening on " + (dir / "a.sock").string()),
            std::string::npos) << m;
  EXPECT_NE(m.find("fd 4: an AF_UNIX SOCK_STREAM socket listening on " + (dir / "b.sock").string()),
            std::string::npos) << m;
  EXPECT_NE(m.find("a single ListenStream="), std::string::npos) << "says what to do: " << m;
  EXPECT_TRUE(env_cleared());
}

TEST(Activation, AFileIsRefusedNamingIt) {
  const auto file = test::temp_dir("act-file") / "not-a-socket";
  { std::ofstream(file) << "x"; }
  Activation a(one(io::UniqueFd(::open(file.c_str(), O_RDONLY))));
  auto r = take_activation_socket();
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, Errc::kInvalidArgument);
  EXPECT_NE(r.error().message.find("fd 3 (LISTEN_FDS=1), which is a regular file (" + file.string() + ")"),
            std::string::npos) << r.error().message;
}

TEST(Activation, ADatagramSocketAndAnAcceptedConnectionAreRefused) {
  {
    Activation a(one(io::UniqueFd(::socket(AF_UNIX, SOCK_DGRAM, 0))));
    auto r = take_activation_socket();
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.error().message.find("an AF_UNIX SOCK_DGRAM socket"), std::string::npos)
        << r.error().message;
  }
  {  // What Accept=yes passes: one connection, not the listening socket.
    int pair[2];
    ASSERT_EQ(::socketpair(AF_UNIX, SOCK_STREAM, 0, pair), 0);
    io::UniqueFd other(pair[1]);
    Activation a(one(io::UniqueFd(pair[0])));
    auto r = take_activation_socket();
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.error().message.find("that is not listening"), std::string::npos) << r.error().message;
    EXPECT_NE(r.error().message.find("Accept=no"), std::string::npos) << r.error().message;
  }
}

TEST(Activation, UnreadableVariablesAreAnError) {
  ::setenv("LISTEN_FDS", "three", 1);
  ::setenv("LISTEN_PID", std::to_string(::getpid()).c_str(), 1);
  auto r = take_activation_socket();
  ::unsetenv("LISTEN_FDS");
  ::unsetenv("LISTEN_PID");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, Errc::kInvalidArgument);
  EXPECT_NE(r.error().message.find("LISTEN_FDS=three"), std::string::npos) << r.error().message;
}

}  // namespace
}  // namespace guise::ipc
