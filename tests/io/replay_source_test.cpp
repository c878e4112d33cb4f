#include "io/replay_source.hpp"

#include <fstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "io/open.hpp"
#include "support/data.hpp"
#include "support/options.hpp"

namespace guise::io {
namespace {

using std::chrono::milliseconds;
constexpr int kCarphoneFrames = 120;

std::unique_ptr<Source> open_ok(const std::string& spec) {
  auto s = open_source(spec, {});
  EXPECT_TRUE(s.ok()) << (s.ok() ? "" : s.error().message);
  return s.ok() ? std::move(*s) : nullptr;
}

TEST(ReplaySource, DecodesEveryFrameOfTheClipWithFfmpeg) {
  auto src = open_ok("replay:" + test::data_path("carphone.mp4").string());
  ASSERT_TRUE(src);
  EXPECT_EQ(src->info().width, 176);
  EXPECT_EQ(src->info().height, 144);
  EXPECT_NEAR(src->info().fps, 29.97, 0.01);
  int n = 0;
  std::uint64_t last_seq = 0;
  for (;;) {
    auto f = src->read(milliseconds(1000));
    if (!f) {
      EXPECT_EQ(f.error().code, Errc::kEndOfStream) << f.error().message;
      break;
    }
    if (n > 0) {
      EXPECT_EQ(f->sequence(), last_seq + 1);
    }
    last_seq = f->sequence();
    ++n;
  }
  EXPECT_EQ(n, kCarphoneFrames);
}

TEST(ReplaySource, LoopsWhenAsked) {
  auto src = open_ok("replay:" + test::data_path("carphone.mp4").string() + "?loop=1");
  ASSERT_TRUE(src);
  for (int i = 0; i < kCarphoneFrames + 5; ++i) {
    auto f = src->read(milliseconds(1000));
    ASSERT_TRUE(f.ok()) << "frame " << i << ": " << f.error().message;
  }
}

TEST(ReplaySource, ReadsAnImageFolderInNameOrder) {
  const auto dir = test::temp_dir("folder");
  for (int i = 0; i < 3; ++i) {
    cv::Mat img(32, 48, CV_8UC3, cv::Scalar(10 * i, 0, 0));
    cv::imwrite((dir / ("f" + std::to_string(2 - i) + ".png")).string(), img);
  }
  std::ofstream(dir / "notes.txt") << "not an image";
  auto src = open_ok("replay:" + dir.string());
  ASSERT_TRUE(src);
  std::vector<int> blue;
  while (auto f = src->read(milliseconds(100))) blue.push_back(f->pixels().at<cv::Vec3b>(0, 0)[0]);
  EXPECT_EQ(blue, (std::vector<int>{20, 10, 0}));
}

TEST(ReplaySource, SimulatedStallTimesOutThenResumes) {
  auto src = open_ok("replay:" + test::data_path("carphone.mp4").string() +
                     "?stall_at=2&stall_for=300");
  ASSERT_TRUE(src);
  ASSERT_TRUE(src->read(milliseconds(100)).ok());
  ASSERT_TRUE(src->read(milliseconds(100)).ok());
  auto stalled = src->read(milliseconds(50));
  ASSERT_FALSE(stalled.ok());
  EXPECT_EQ(stalled.error().code, Errc::kTimeout);
  Result<CameraFrame> resumed = make_error(Errc::kTimeout, "");
  for (int i = 0; i < 20 && !resumed.ok(); ++i) resumed = src->read(milliseconds(100));
  ASSERT_TRUE(resumed.ok());
  EXPECT_EQ(resumed->sequence(), 2u);
}

TEST(ReplaySource, StallEveryRepeatsTheStall) {
  auto src = open_ok("replay:" + test::data_path("carphone.mp4").string() +
                     "?loop=1&stall_at=2&stall_for=100&stall_every=3");
  ASSERT_TRUE(src);
  // Frames 0 and 1, a stall, 2..4, a stall, 5..7, a stall: every 3 frames after frame 2.
  std::vector<std::uint64_t> after_stall;
  bool stalled = false;
  for (int i = 0; i < 200 && after_stall.size() < 3; ++i) {
    auto f = src->read(milliseconds(20));
    if (!f) {
      ASSERT_EQ(f.error().code, Errc::kTimeout) << f.error().message;
      stalled = true;
      continue;
    }
    if (stalled) after_stall.push_back(f->sequence());
    stalled = false;
  }
  EXPECT_EQ(after_stall, (std::vector<std::uint64_t>{2, 5, 8}));
  auto bad = open_source("replay:" + test::data_path("carphone.mp4").string() +
                         "?stall_at=2&stall_for=100&stall_every=-1", {});
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().message.find("stall_every"), std::string::npos);
}

TEST(ReplaySource, InterruptWakesABlockedRead) {
  auto src = open_ok("replay:" + test::data_path("carphone.mp4").string() +
                     "?stall_at=1&stall_for=60000");
  ASSERT_TRUE(src);
  ASSERT_TRUE(src->read(milliseconds(100)).ok());
  src->interrupt();
  auto r = src->read(milliseconds(60000));  // returns at once, not after a minute
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, Errc::kTimeout);
}

TEST(ReplaySource, BadInputGivesClearErrors) {
  auto missing = open_source("replay:/nonexistent/clip.mp4", {});
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.error().code, Errc::kNotFound);
  EXPECT_NE(missing.error().message.find("/nonexistent/clip.mp4"), std::string::npos);

  const auto dir = test::temp_dir("bad");
  const auto garbage = dir / "garbage.mp4";
  std::ofstream(garbage) << std::string(4096, 'x');
  auto corrupt = open_source("replay:" + garbage.string(), {});
  ASSERT_FALSE(corrupt.ok());
  EXPECT_EQ(corrupt.error().code, Errc::kCorrupt);
  EXPECT_NE(corrupt.error().message.find("ffprobe"), std::string::npos);

  // A truncated copy of the real clip: what decodes is delivered, then the stream ends.
  std::ifstream in(test::data_path("carphone.mp4"), std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), {});
  const auto truncated = dir / "truncated.mp4";
  std::ofstream(truncated, std::ios::binary) << bytes.substr(0, bytes.size() / 3);
  auto t = open_source("replay:" + truncated.string(), {});
  if (t.ok()) {
    int n = 0;
    while ((*t)->read(milliseconds(100)).ok()) ++n;
    EXPECT_LT(n, kCarphoneFrames);
  } else {
    EXPECT_EQ(t.error().code, Errc::kCorrupt);
  }

  const auto empty_dir = test::temp_dir("empty");
  auto none = open_source("replay:" + empty_dir.string(), {});
  ASSERT_FALSE(none.ok());
  EXPECT_NE(none.error().message.find("no images"), std::string::npos);

  auto unknown = open_source("replay:x?speed=2", {});
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(unknown.error().message.find("unknown replay option 'speed'"), std::string::npos);

  auto kind = open_source("webcam:/dev/video0", {});
  ASSERT_FALSE(kind.ok());
  EXPECT_NE(kind.error().message.find("unknown kind 'webcam'"), std::string::npos);
}

TEST(ReplayOptions, NegativeStallsAreRefusedWithTheSpec) {
  ASSERT_TRUE(ReplayOptions{}.validate().ok());
  guise::test::expect_refused(ReplayOptions{}, [](ReplayOptions& o) { o.stall_at = -1; }, "stall_at");
  const auto r = open_source("replay:" + test::data_path("carphone.mp4").string() +
                             "?stall_every=-2", {});
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("stall_every"), std::string::npos) << r.error().message;
  EXPECT_NE(r.error().message.find("?stall_every=-2"), std::string::npos) << r.error().message;
}

}  // namespace
}  // namespace guise::io
