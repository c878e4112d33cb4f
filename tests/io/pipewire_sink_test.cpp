#include "io/pipewire_sink.hpp"

#include <cstdlib>
#include <optional>
#include <string>

#include <gtest/gtest.h>

#include "io/open.hpp"
#include "render/access.hpp"
#include "support/data.hpp"

namespace guise::io {
namespace {

/// Points libpipewire at an empty runtime folder (no server there) for one test.
class NoServer {
 public:
  NoServer() : dir_(test::temp_dir("pipewire")) {
    save("XDG_RUNTIME_DIR", runtime_);
    save("PIPEWIRE_REMOTE", remote_);
    save("PIPEWIRE_RUNTIME_DIR", pw_runtime_);
    ::setenv("XDG_RUNTIME_DIR", dir_.c_str(), 1);
    ::unsetenv("PIPEWIRE_REMOTE");
    ::unsetenv("PIPEWIRE_RUNTIME_DIR");
  }
  ~NoServer() {
    restore("XDG_RUNTIME_DIR", runtime_);
    restore("PIPEWIRE_REMOTE", remote_);
    restore("PIPEWIRE_RUNTIME_DIR", pw_runtime_);
  }
  const std::filesystem::path& dir() const { return dir_; }

 private:
  static void save(const char* name, std::optional<std::string>& to) {
    if (const char* v = std::getenv(name)) to = v;
  }
  static void restore(const char* name, const std::optional<std::string>& v) {
    if (v) {
      ::setenv(name, v->c_str(), 1);
    } else {
      ::unsetenv(name);
    }
  }
  std::filesystem::path dir_;
  std::optional<std::string> runtime_, remote_, pw_runtime_;
};

TEST(PipewireNames, DefaultsToGuise) {
  auto n = pipewire_names({"pipewire", "", {}});
  ASSERT_TRUE(n.ok()) << n.error().message;
  EXPECT_EQ(n->node_name, "guise");
  EXPECT_EQ(n->description, "guise");
}

TEST(PipewireNames, TargetIsTheLabelAndANodeNameIsDerived) {
  auto n = pipewire_names({"pipewire", "Work Camera", {}});
  ASSERT_TRUE(n.ok()) << n.error().message;
  EXPECT_EQ(n->description, "Work Camera");
  EXPECT_EQ(n->node_name, "work-camera");
}

TEST(PipewireNames, OptionsOverride) {
  auto spec = parse_spec("pipewire:cam?description=Guise Cam&node=guise.cam", "sink");
  ASSERT_TRUE(spec.ok());
  auto n = pipewire_names(*spec);
  ASSERT_TRUE(n.ok()) << n.error().message;
  EXPECT_EQ(n->description, "Guise Cam");
  EXPECT_EQ(n->node_name, "guise.cam");
}

TEST(PipewireNames, UnknownOptionIsRefusedWithTheAllowedOnes) {
  auto n = pipewire_names({"pipewire", "", {{"size", "1"}}});
  ASSERT_FALSE(n.ok());
  EXPECT_EQ(n.error().code, Errc::kInvalidArgument);
  EXPECT_NE(n.error().message.find("?description="), std::string::npos) << n.error().message;
}

TEST(PipewireSocket, FollowsTheEnvironment) {
  NoServer env;
  EXPECT_EQ(pipewire_socket_path(), (env.dir() / "pipewire-0").string());
  ::setenv("PIPEWIRE_REMOTE", "/run/elsewhere/pw", 1);
  EXPECT_EQ(pipewire_socket_path(), "/run/elsewhere/pw");
  ::unsetenv("PIPEWIRE_REMOTE");
  EXPECT_FALSE(pipewire_server_reachable()) << "nothing listens in an empty folder";
}

// guised never needs a server: the sink opens, takes frames and says where it looks.
TEST(PipewireSink, OpensAndWritesWithoutAServer) {
  NoServer env;
  const OutputFormat fmt{64, 48, 30, PixelFormat::kYuyv};
  auto sink = open_sink("pipewire", fmt);
  if (!pipewire_supported()) {
    ASSERT_FALSE(sink.ok());
    EXPECT_EQ(sink.error().code, Errc::kUnsupported);
    EXPECT_NE(sink.error().message.find("libpipewire"), std::string::npos);
    GTEST_SKIP() << "built without libpipewire-0.3";
  }
  ASSERT_TRUE(sink.ok()) << sink.error().message;
  EXPECT_NE((*sink)->description().find("pipewire:guise"), std::string::npos);
  BufferPool pool(64, 48, CV_8UC3, 2);
  for (int i = 0; i < 5; ++i) {
    RenderedFrame f(*pool.acquire(), static_cast<std::uint64_t>(i), 0);
    f.mutable_pixels(RenderAccess::key()).setTo(cv::Scalar::all(40 * i));
    ASSERT_TRUE((*sink)->write(f).ok());
  }
  const SinkStatus st = (*sink)->status();
  EXPECT_EQ(st.state, "no server");
  EXPECT_EQ(st.consumers, 0);
  EXPECT_EQ(st.delivered.value_or(99), 0u);
  EXPECT_TRUE((*sink)->close().ok());
  EXPECT_TRUE((*sink)->close().ok()) << "close is idempotent";
}

TEST(PipewireSink, WrongFrameSizeIsAnError) {
  NoServer env;
  if (!pipewire_supported()) GTEST_SKIP() << "built without libpipewire-0.3";
  auto sink = open_sink("pipewire:test", {64, 48, 30, PixelFormat::kYuyv});
  ASSERT_TRUE(sink.ok()) << sink.error().message;
  BufferPool pool(32, 16, CV_8UC3, 1);
  RenderedFrame f(*pool.acquire(), 0, 0);
  auto r = (*sink)->write(f);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, Errc::kInvalidArgument);
}

TEST(PipewireSink, OddSizeIsRefused) {
  auto sink = open_sink("pipewire", {63, 48, 30, PixelFormat::kYuyv});
  ASSERT_FALSE(sink.ok());
  EXPECT_EQ(sink.error().code, pipewire_supported() ? Errc::kInvalidArgument : Errc::kUnsupported);
}

}  // namespace
}  // namespace guise::io
