#include "core/frame.hpp"

#include <gtest/gtest.h>

namespace guise {
namespace {

TEST(BufferPool, HandsOutEachBufferOnceAndRecyclesIt) {
  BufferPool pool(8, 4, CV_8UC3, 2);
  auto a = pool.acquire();
  auto b = pool.acquire();
  ASSERT_TRUE(a && b);
  EXPECT_NE(a->mat().data, b->mat().data);
  EXPECT_FALSE(pool.acquire().has_value()) << "an exhausted pool must not allocate";
  const auto* data = a->mat().data;
  a.reset();
  auto c = pool.acquire();
  ASSERT_TRUE(c);
  EXPECT_EQ(c->mat().data, data) << "a released buffer is handed out again";
}

TEST(BufferPool, SharedRefsKeepTheBufferUntilTheLastGoes) {
  BufferPool pool(4, 4, CV_8UC3, 1);
  auto a = pool.acquire();
  ASSERT_TRUE(a);
  {
    BufferPool::Ref copy = *a;
    EXPECT_EQ(copy.use_count(), 2);
    a.reset();
    EXPECT_EQ(pool.available(), 0u);
  }
  EXPECT_EQ(pool.available(), 1u);
}

TEST(Frame, CarriesSequenceTimestampAndSize) {
  BufferPool pool(16, 8, CV_8UC3, 1);
  CameraFrame frame(*pool.acquire(), 42, 1000);
  EXPECT_EQ(frame.sequence(), 42u);
  EXPECT_EQ(frame.timestamp(), 1000);
  EXPECT_EQ(frame.width(), 16);
  EXPECT_EQ(frame.height(), 8);
  frame.mutable_pixels(CaptureAccess::key()).setTo(cv::Scalar(1, 2, 3));
  EXPECT_EQ(frame.pixels().at<cv::Vec3b>(0, 0), cv::Vec3b(1, 2, 3));
}

// The privacy invariant, checked by the compiler: a camera frame is not a rendered frame.
static_assert(!std::is_convertible_v<CameraFrame, RenderedFrame>);
static_assert(!std::is_constructible_v<RenderedFrame, CameraFrame>);
static_assert(!std::is_default_constructible_v<RenderKey>);
static_assert(!std::is_default_constructible_v<CaptureKey>);

}  // namespace
}  // namespace guise
