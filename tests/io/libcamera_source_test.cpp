#include "io/libcamera_source.hpp"

#include <chrono>

#include <gtest/gtest.h>

#include "io/devices.hpp"

namespace guise::io {
namespace {

using namespace std::chrono_literals;

constexpr auto kFrameTimeout = 3000ms;
constexpr int kFramesToRead = 5;

bool contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

TEST(LibcameraSource, NoCameraIsNotFoundWithAHint) {
  if (!libcamera_built()) GTEST_SKIP() << "built without libcamera";
  if (!list_libcamera_cameras().empty()) GTEST_SKIP() << "this machine has a libcamera camera";
  auto s = open_libcamera_source(Spec{"libcamera", "", {}}, CaptureRequest{});
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().code, Errc::kNotFound);
  EXPECT_TRUE(contains(s.error().message, "libcamera finds no camera")) << s.error().message;
  EXPECT_TRUE(contains(s.error().message, "v4l2:/dev/videoN")) << s.error().message;
}

TEST(LibcameraSource, UnknownIdIsNotFound) {
  if (!libcamera_built()) GTEST_SKIP() << "built without libcamera";
  auto s = open_libcamera_source(Spec{"libcamera", "/no/such/camera", {}}, CaptureRequest{});
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().code, Errc::kNotFound);
  EXPECT_TRUE(contains(s.error().message, "no libcamera camera '/no/such/camera'"))
      << s.error().message;
}

TEST(LibcameraSource, BadRequestIsRefused) {
  CaptureRequest r;
  r.width = 0;
  auto s = open_libcamera_source(Spec{"libcamera", "", {}}, r);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().code, libcamera_built() ? Errc::kInvalidArgument : Errc::kUnsupported);
}

TEST(LibcameraSource, StreamsFromTheFirstCamera) {
  const auto cameras = list_libcamera_cameras();
  if (cameras.empty()) GTEST_SKIP() << "libcamera lists no camera on this machine";
  CaptureRequest r;
  r.width = 640;
  r.height = 480;
  auto s = open_libcamera_source(Spec{"libcamera", "", {}}, r);
  if (!s.ok() && s.error().code == Errc::kUnsupported) {
    GTEST_SKIP() << "first camera offers no format guise reads: " << s.error().message;
  }
  ASSERT_TRUE(s.ok()) << s.error().message;
  const auto info = (*s)->info();
  EXPECT_TRUE(contains(info.description, cameras.front())) << info.description;
  TimestampNs last = 0;
  for (int i = 0; i < kFramesToRead; ++i) {
    auto f = (*s)->read(kFrameTimeout);
    ASSERT_TRUE(f.ok()) << f.error().message;
    EXPECT_EQ(f->width(), info.width);
    EXPECT_EQ(f->height(), info.height);
    EXPECT_GT(f->timestamp(), last);
    last = f->timestamp();
  }
  (*s)->interrupt();
  auto woken = (*s)->read(60'000ms);
  EXPECT_FALSE(woken.ok());
}

}  // namespace
}  // namespace guise::io
