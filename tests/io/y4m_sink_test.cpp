#include "io/y4m_sink.hpp"

#include <sys/stat.h>
#include <sys/sysmacros.h>

#include <filesystem>
#include <fstream>
#include <thread>

#include <gtest/gtest.h>

#include "render/access.hpp"
#include "support/data.hpp"

namespace guise::io {
namespace {

namespace fs = std::filesystem;

RenderedFrame grey_frame(BufferPool& pool, int level) {
  RenderedFrame f(*pool.acquire(), 0, 0);
  f.mutable_pixels(RenderAccess::key()).setTo(cv::Scalar::all(level));
  return f;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

std::size_t partials(const fs::path& dir) {
  std::size_t n = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.path().filename().string().ends_with(".partial")) ++n;
  }
  return n;
}

const OutputFormat kSmall{32, 16, 30, PixelFormat::kI420};

TEST(Y4mSink, WritesHeaderAndFramesAndPublishesOnClose) {
  const auto dir = test::temp_dir("y4m");
  const auto path = dir / "out.y4m";
  const OutputFormat fmt{64, 48, 25, PixelFormat::kI420};
  BufferPool pool(64, 48, CV_8UC3, 2);
  {
    auto sink = open_y4m_sink({"y4m", path.string(), {}}, fmt);
    ASSERT_TRUE(sink.ok()) << sink.error().message;
    for (int i = 0; i < 3; ++i) ASSERT_TRUE((*sink)->write(grey_frame(pool, 128)).ok());
    EXPECT_FALSE(fs::exists(path)) << "the file appears only when complete";
    EXPECT_EQ(partials(dir), 1u) << "written to a temporary file beside it";
  }
  ASSERT_TRUE(fs::exists(path));
  EXPECT_EQ(partials(dir), 0u);
  const std::string data = slurp(path);
  const std::string header = "YUV4MPEG2 W64 H48 F25:1 Ip A1:1 C420jpeg\n";
  ASSERT_EQ(data.substr(0, header.size()), header);
  const std::size_t frame = 6 + 64 * 48 * 3 / 2;
  EXPECT_EQ(data.size(), header.size() + 3 * frame);
  EXPECT_EQ(data.substr(header.size(), 6), "FRAME\n");
}

TEST(Y4mSink, RefusesUnwritablePathsAndOddSizes) {
  auto bad = open_y4m_sink({"y4m", "/nonexistent-dir/out.y4m", {}}, {64, 48, 30, PixelFormat::kI420});
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().code, Errc::kIo);
  EXPECT_NE(bad.error().message.find("/nonexistent-dir/out.y4m"), std::string::npos);
  auto odd = open_y4m_sink({"y4m", "/tmp/x.y4m", {}}, {63, 48, 30, PixelFormat::kI420});
  ASSERT_FALSE(odd.ok());
  EXPECT_EQ(odd.error().code, Errc::kInvalidArgument);
}

TEST(Y4mSink, FifoDropsUntilAReaderComesAndSurvivesItLeaving) {
  const auto dir = test::temp_dir("fifo");
  const auto path = dir / "cam.y4m";
  ASSERT_EQ(mkfifo(path.c_str(), 0600), 0);
  const OutputFormat fmt{32, 16, 30, PixelFormat::kI420};
  BufferPool pool(32, 16, CV_8UC3, 2);
  auto sink = open_y4m_sink({"y4m", path.string(), {}}, fmt);
  ASSERT_TRUE(sink.ok()) << sink.error().message;
  EXPECT_TRUE((*sink)->write(grey_frame(pool, 10)).ok()) << "no reader: dropped, not an error";

  for (int round = 0; round < 2; ++round) {
    std::string got;
    std::thread reader([&] {
      std::ifstream in(path, std::ios::binary);
      char buf[4096];
      in.read(buf, 100);
      got.assign(buf, static_cast<std::size_t>(in.gcount()));
    });
    // Keep writing until the reader has what it wanted and closed the fifo (EPIPE).
    while (got.empty()) {
      ASSERT_TRUE((*sink)->write(grey_frame(pool, 10)).ok());
      std::this_thread::yield();
    }
    reader.join();
    EXPECT_EQ(got.substr(0, 9), "YUV4MPEG2") << "each new reader gets a stream header";
    for (int i = 0; i < 5; ++i) EXPECT_TRUE((*sink)->write(grey_frame(pool, 10)).ok());
  }
}

// A character device is written in place: renaming a file onto it would replace the node
// (as root, `--out /dev/null` once turned /dev/null into a plain file for the machine).
// The test makes its own null device where it may (root), and uses /dev/null itself
// otherwise (opening it for writing cannot harm it once the sink is right).
TEST(Y4mSink, CharacterDevicesAreWrittenInPlaceNeverReplaced) {
  const auto dir = test::temp_dir("y4m-dev");
  fs::path dev = dir / "null";
  if (::mknod(dev.c_str(), S_IFCHR | 0666, makedev(1, 3)) != 0) dev = "/dev/null";
  BufferPool pool(32, 16, CV_8UC3, 2);
  {
    auto sink = open_y4m_sink({"y4m", dev.string(), {}}, kSmall);
    ASSERT_TRUE(sink.ok()) << sink.error().message;
    for (int i = 0; i < 3; ++i) ASSERT_TRUE((*sink)->write(grey_frame(pool, 7)).ok());
    EXPECT_TRUE((*sink)->close().ok());
  }
  struct stat st {};
  ASSERT_EQ(::stat(dev.c_str(), &st), 0);
  EXPECT_TRUE(S_ISCHR(st.st_mode)) << dev << " is no longer a character device";
  EXPECT_EQ(st.st_rdev, makedev(1, 3));
  EXPECT_EQ(partials(dir), 0u);
}

TEST(Y4mSink, AFullDeviceIsAnErrorAndStaysADevice) {
  struct stat st {};
  if (::stat("/dev/full", &st) != 0 || !S_ISCHR(st.st_mode)) GTEST_SKIP() << "no /dev/full";
  BufferPool pool(32, 16, CV_8UC3, 2);
  auto sink = open_y4m_sink({"y4m", "/dev/full", {}}, kSmall);
  ASSERT_TRUE(sink.ok()) << sink.error().message;
  auto w = (*sink)->write(grey_frame(pool, 7));
  ASSERT_FALSE(w.ok());
  EXPECT_NE(w.error().message.find("/dev/full"), std::string::npos) << w.error().message;
  EXPECT_FALSE((*sink)->close().ok()) << "the lost output is reported at close too";
  ASSERT_EQ(::stat("/dev/full", &st), 0);
  EXPECT_TRUE(S_ISCHR(st.st_mode));
}

TEST(Y4mSink, RefusesFoldersAndSocketsAtOpen) {
  const auto dir = test::temp_dir("y4m-dir");
  auto d = open_y4m_sink({"y4m", dir.string(), {}}, kSmall);
  ASSERT_FALSE(d.ok());
  EXPECT_EQ(d.error().code, Errc::kInvalidArgument);
  EXPECT_NE(d.error().message.find("a folder"), std::string::npos) << d.error().message;
  EXPECT_EQ(partials(dir.parent_path()), 0u) << "nothing created beside the folder";
  EXPECT_TRUE(fs::is_directory(dir));
}

TEST(Y4mSink, ReplacesTheFileASymlinkNamesNotTheLink) {
  const auto dir = test::temp_dir("y4m-link");
  const auto real = dir / "real.y4m", link = dir / "link.y4m";
  { std::ofstream(real) << "old"; }
  fs::create_symlink(real, link);
  BufferPool pool(32, 16, CV_8UC3, 2);
  {
    auto sink = open_y4m_sink({"y4m", link.string(), {}}, kSmall);
    ASSERT_TRUE(sink.ok()) << sink.error().message;
    ASSERT_TRUE((*sink)->write(grey_frame(pool, 7)).ok());
    EXPECT_EQ(slurp(real), "old") << "the old file stays until the new one is complete";
    ASSERT_TRUE((*sink)->close().ok());
  }
  EXPECT_TRUE(fs::is_symlink(link));
  EXPECT_EQ(slurp(real).substr(0, 9), "YUV4MPEG2");
}

TEST(Y4mSink, NeverTouchesAFileNamedLikeItsTemporary) {
  const auto dir = test::temp_dir("y4m-tmp");
  const auto path = dir / "out.y4m";
  { std::ofstream(path.string() + ".partial") << "someone else's"; }
  BufferPool pool(32, 16, CV_8UC3, 2);
  {
    auto sink = open_y4m_sink({"y4m", path.string(), {}}, kSmall);
    ASSERT_TRUE(sink.ok());
    ASSERT_TRUE((*sink)->write(grey_frame(pool, 7)).ok());
  }
  EXPECT_EQ(slurp(path.string() + ".partial"), "someone else's");
  EXPECT_TRUE(fs::exists(path));
}

TEST(Y4mSink, RefusesFrameRatesAYuv4mpegReaderCannotTake) {
  for (int fps : {0, -1, kMaxY4mFps + 1}) {
    auto s = open_y4m_sink({"y4m", "/tmp/never.y4m", {}}, {32, 16, fps, PixelFormat::kI420});
    ASSERT_FALSE(s.ok()) << fps;
    EXPECT_NE(s.error().message.find("frame rate"), std::string::npos);
  }
  EXPECT_FALSE(fs::exists("/tmp/never.y4m"));
}

TEST(Y4mSink, TwoSinksOnOneFileAreRefused) {
  const auto dir = test::temp_dir("y4m-twice");
  const std::string a = (dir / "a.y4m").string();
  EXPECT_TRUE(check_y4m_targets({a, (dir / "b.y4m").string()}).ok());
  EXPECT_TRUE(check_y4m_targets({"/dev/null", "/dev/null"}).ok()) << "devices may repeat";
  auto same = check_y4m_targets({a, (dir / "." / "a.y4m").string()});
  ASSERT_FALSE(same.ok());
  EXPECT_NE(same.error().message.find("same file"), std::string::npos);
  EXPECT_FALSE(check_y4m_targets({"-", "-"}).ok());
}

}  // namespace
}  // namespace guise::io
