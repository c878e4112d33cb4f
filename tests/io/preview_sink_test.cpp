#include "preview/preview_sink.hpp"

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>
#include <opencv2/core.hpp>

#include "io/devices.hpp"

extern char** environ;

namespace guise::io {
namespace {

using namespace std::chrono_literals;

// An upper bound only: llvmpipe in the TCG guest needs tens of seconds for a first frame.
constexpr auto kSnapshotTimeout = 120'000ms;
constexpr int kPixelTolerance = 2;  // llvmpipe's texture blit of an unscaled image is exact

// An X display for the test: the one in DISPLAY, else a private Xvfb (what `xvfb-run -a`
// does: -displayfd picks a free display and says which once the server is ready).
class XDisplay {
 public:
  XDisplay() {
    if (const char* d = std::getenv("DISPLAY"); d && *d) {
      ok_ = true;
      return;
    }
    const char* xvfb = "/usr/bin/Xvfb";
    if (!std::filesystem::exists(xvfb)) {
      why_ = "no DISPLAY and no Xvfb (apt-get install xvfb)";
      return;
    }
    int fds[2];
    if (::pipe(fds) != 0) return;
    const std::string fd_arg = std::to_string(fds[1]);
    const char* argv[] = {xvfb, "-displayfd", fd_arg.c_str(), "-screen", "0", "1280x720x24",
                          "-nolisten", "tcp", "-noreset", nullptr};
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addclose(&actions, fds[0]);
    posix_spawn_file_actions_addopen(&actions, 2, "/dev/null", O_WRONLY, 0);
    const int rc = posix_spawn(&pid_, xvfb, &actions, nullptr, const_cast<char**>(argv), environ);
    posix_spawn_file_actions_destroy(&actions);
    ::close(fds[1]);
    if (rc != 0) {
      ::close(fds[0]);
      why_ = "cannot start Xvfb";
      pid_ = -1;
      return;
    }
    std::string number;
    char c;
    while (::read(fds[0], &c, 1) == 1 && c != '\n') number += c;
    ::close(fds[0]);
    if (number.empty()) {
      why_ = "Xvfb did not start";
      return;
    }
    ::setenv("DISPLAY", (":" + number).c_str(), 1);
    ok_ = true;
  }
  ~XDisplay() {
    if (pid_ > 0) {
      ::kill(pid_, SIGTERM);
      ::waitpid(pid_, nullptr, 0);
      ::unsetenv("DISPLAY");
    }
  }
  bool ok() const { return ok_; }
  const std::string& why() const { return why_; }

 private:
  pid_t pid_ = -1;
  bool ok_ = false;
  std::string why_;
};

class PreviewSinkTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { display_ = new XDisplay(); }
  static void TearDownTestSuite() {
    delete display_;
    display_ = nullptr;
  }
  void SetUp() override {
    if (!display_->ok()) GTEST_SKIP() << display_->why();
  }
  static OutputFormat format() {
    OutputFormat f;
    f.width = 320;
    f.height = 240;
    return f;
  }
  static XDisplay* display_;
};
XDisplay* PreviewSinkTest::display_ = nullptr;

// Left half red, right half blue, a green top band: shows orientation and channel order.
RenderedFrame pattern_frame(BufferPool& pool) {
  auto ref = pool.acquire();
  EXPECT_TRUE(ref.has_value());
  cv::Mat& m = ref->mat();
  m.setTo(cv::Scalar(0, 0, 255));
  m(cv::Rect(m.cols / 2, 0, m.cols / 2, m.rows)).setTo(cv::Scalar(255, 0, 0));
  m(cv::Rect(0, 0, m.cols, m.rows / 8)).setTo(cv::Scalar(0, 255, 0));
  return RenderedFrame(std::move(*ref), 1, monotonic_now_ns());
}

void expect_pixel(const cv::Mat& img, int x, int y, cv::Vec3b bgr) {
  const cv::Vec3b got = img.at<cv::Vec3b>(y, x);
  for (int c = 0; c < 3; ++c) {
    EXPECT_NEAR(got[c], bgr[c], kPixelTolerance) << "at " << x << "," << y << " channel " << c;
  }
}

TEST_F(PreviewSinkTest, ShowsTheFrame) {
  auto sink = PreviewSink::open(format());
  ASSERT_TRUE(sink.ok()) << sink.error().message;
  EXPECT_NE((*sink)->description().find("preview 320x240"), std::string::npos);
  BufferPool pool(320, 240, CV_8UC3, 2);
  ASSERT_TRUE((*sink)->write(pattern_frame(pool)).ok());
  auto shot = (*sink)->snapshot(kSnapshotTimeout);
  ASSERT_TRUE(shot.ok()) << shot.error().message;
  ASSERT_EQ(shot->cols, 320);
  ASSERT_EQ(shot->rows, 240);
  expect_pixel(*shot, 80, 120, {0, 0, 255});   // red, left
  expect_pixel(*shot, 240, 120, {255, 0, 0});  // blue, right
  expect_pixel(*shot, 160, 10, {0, 255, 0});   // green band at the top
}

// The guided capture's prompt: a caption in a dark band along the bottom of the preview
// (the cameras never get it), removed again with "".
TEST_F(PreviewSinkTest, ShowsACaptionUntilItIsRemoved) {
  auto sink = PreviewSink::open(format());
  ASSERT_TRUE(sink.ok()) << sink.error().message;
  BufferPool pool(320, 240, CV_8UC3, 2);
  (*sink)->set_caption("[2/3] joy: smile broadly - 2");
  ASSERT_TRUE((*sink)->write(pattern_frame(pool)).ok());
  auto shot = (*sink)->snapshot(kSnapshotTimeout);
  ASSERT_TRUE(shot.ok()) << shot.error().message;
  const cv::Mat band = (*shot)(cv::Rect(0, 240 - 24, 320, 24));
  cv::Mat grey;
  cv::cvtColor(band, grey, cv::COLOR_BGR2GRAY);
  EXPECT_GT(cv::countNonZero(grey > 200), 50) << "white text in the band";
  EXPECT_GT(cv::countNonZero(grey < 40), 2000) << "on a dark band";
  expect_pixel(*shot, 80, 120, {0, 0, 255});  // the picture above it as it was
  (*sink)->set_caption("");
  ASSERT_TRUE((*sink)->write(pattern_frame(pool)).ok());
  shot = (*sink)->snapshot(kSnapshotTimeout);
  ASSERT_TRUE(shot.ok());
  expect_pixel(*shot, 80, 230, {0, 0, 255});
  expect_pixel(*shot, 240, 230, {255, 0, 0});
}

TEST_F(PreviewSinkTest, ClosingTheWindowEndsTheSinkOnly) {
  auto sink = PreviewSink::open(format());
  ASSERT_TRUE(sink.ok()) << sink.error().message;
  BufferPool pool(320, 240, CV_8UC3, 2);
  ASSERT_TRUE((*sink)->write(pattern_frame(pool)).ok());
  (*sink)->request_close();  // what the window manager's close button does
  auto shot = (*sink)->snapshot(kSnapshotTimeout);
  ASSERT_FALSE(shot.ok());
  EXPECT_EQ(shot.error().code, Errc::kEndOfStream);
  EXPECT_TRUE((*sink)->closed());
  auto w = (*sink)->write(pattern_frame(pool));
  ASSERT_FALSE(w.ok());
  EXPECT_EQ(w.error().code, Errc::kEndOfStream);
  EXPECT_NE(w.error().message.find("closed"), std::string::npos) << w.error().message;
}

TEST_F(PreviewSinkTest, OnePreviewAtATimeAndReopenable) {
  {
    auto first = open_preview_sink(Spec{"preview", "", {}}, format());
    ASSERT_TRUE(first.ok()) << first.error().message;
    auto second = open_preview_sink(Spec{"preview", "", {}}, format());
    ASSERT_FALSE(second.ok());
    EXPECT_EQ(second.error().code, Errc::kBusy);
  }
  auto again = open_preview_sink(Spec{"preview", "", {}}, format());
  EXPECT_TRUE(again.ok()) << again.error().message;
}

TEST_F(PreviewSinkTest, WrongFrameSizeIsRefused) {
  auto sink = PreviewSink::open(format());
  ASSERT_TRUE(sink.ok()) << sink.error().message;
  BufferPool pool(160, 120, CV_8UC3, 1);
  auto w = (*sink)->write(pattern_frame(pool));
  ASSERT_FALSE(w.ok());
  EXPECT_EQ(w.error().code, Errc::kInvalidArgument);
}

TEST(PreviewSinkNoDisplay, SaysThatItNeedsADisplay) {
  const char* old = std::getenv("DISPLAY");
  const std::string saved = old ? old : "";
  ::unsetenv("DISPLAY");
  OutputFormat f;
  f.width = 320;
  f.height = 240;
  auto sink = PreviewSink::open(f);
  if (!saved.empty()) ::setenv("DISPLAY", saved.c_str(), 1);
  if (sink.ok() && std::getenv("WAYLAND_DISPLAY")) GTEST_SKIP() << "a Wayland session";
  ASSERT_FALSE(sink.ok());
  EXPECT_EQ(sink.error().code, Errc::kUnsupported);
  EXPECT_NE(sink.error().message.find("DISPLAY"), std::string::npos) << sink.error().message;
}

}  // namespace
}  // namespace guise::io
