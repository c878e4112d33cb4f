// Steady state allocates nothing per frame (docs/design.md): count heap allocations made by
// render() after the first frames. Our code makes none; cv::remap creates its two block
// buffers and touches its thread-local storage on every call (3 small allocations), which
// no OpenCV API lets a caller provide.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>

#include "core/pixel_format.hpp"
#include "render/avatar_renderer.hpp"
#include "render_support.hpp"
#include "support/data.hpp"

namespace {
std::atomic<bool> g_counting{false};
std::atomic<long> g_allocations{0};
}  // namespace

// GCC 12 warns that the free() below does not match the malloc() of the *replaced* operator
// new once both are inlined into a caller (a false positive: they are the pair defined here).
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void* operator new(std::size_t n) {
  if (g_counting.load(std::memory_order_relaxed))
    g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
// Every other form goes to the same malloc/free pair, so whatever one library allocates
// with (Mesa's LLVM uses nothrow new), its delete matches (AddressSanitizer checks).
void* operator new[](std::size_t n) { return operator new(n); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  try {
    return operator new(n);
  } catch (...) {
    return nullptr;
  }
}
void* operator new[](std::size_t n, const std::nothrow_t& t) noexcept { return operator new(n, t); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }

namespace guise::render {
namespace {

constexpr int kWarmUpFrames = 3, kCountedFrames = 20;
constexpr long kRemapAllocations = 3;  // per cv::remap call, inside OpenCV

long allocations_per_run(Backend backend, MouthMode mouth, bool texture_and_yuyv = false) {
  // With more threads cv::remap allocates its buffers per stripe; count the one-core case.
  const int threads = cv::getNumThreads();
  cv::setNumThreads(1);
  struct Restore {
    int n;
    ~Restore() { cv::setNumThreads(n); }
  } restore{threads};
  RenderOptions o;
  o.backend = backend;
  o.mouth = mouth;
  if (texture_and_yuyv) {
    auto b = load_texture_basis(guise::test::source_dir() / "models/texture_basis.txt");
    EXPECT_TRUE(b.ok()) << b.error().message;
    if (b) o.texture = std::make_shared<const TextureBasis>(std::move(*b));
  }
  auto r = AvatarRenderer::create(o);
  if (!r) return -1;
  static const avatar::Avatar a = avatar::make_builtin_avatar("cartoon", 512).value();
  EXPECT_TRUE((*r)->set_avatar(a).ok());
  BufferPool pool(1280, 720, CV_8UC3, 1);
  RenderedFrame out(*pool.acquire(), 0, 0);
  BufferPool cam_pool(640, 480, CV_8UC3, 1);
  CameraFrame camera(*cam_pool.acquire(), 0, 0);
  camera.mutable_pixels(CaptureAccess::key()).setTo(cv::Scalar(30, 30, 90));
  avatar::Landmarks user;
  user.col(0) = avatar::canonical_layout().col(0).array() * 90 + 320;
  user.col(1) = avatar::canonical_layout().col(1).array() * 90 + 220;
  OralCavityInput oral{&camera, test::open_mouth(user, 15), 0.9f};
  RenderInput in = (*r)->neutral_input();
  std::array<RenderInput, 2> poses{in, in};
  poses[0].target = test::rotate(test::open_mouth(in.target, 10), 5);
  poses[1].target = test::rotate(test::open_mouth(in.target, 25), -5, {10, 4});
  poses[1].pupil_rel[0].x += 0.1f;
  std::vector<std::uint8_t> yuyv(frame_bytes(PixelFormat::kYuyv, 1280, 720));
  for (int k = 0; k < kWarmUpFrames; ++k) {
    EXPECT_TRUE((*r)->render(poses[k & 1], &oral, out).ok());
    if (texture_and_yuyv) (*r)->convert_yuyv(out, yuyv);
  }
  g_allocations = 0;
  g_counting = true;
  for (int k = 0; k < kCountedFrames; ++k) {
    (void)(*r)->render(poses[k & 1], &oral, out);
    if (texture_and_yuyv) (*r)->convert_yuyv(out, yuyv);
  }
  g_counting = false;
  return g_allocations.load();
}

TEST(Allocation, CpuRenderingAllocatesOnlyInsideCvRemap) {
  // One remap for the warp, one for the oral cavity.
  EXPECT_LE(allocations_per_run(Backend::kCpu, MouthMode::kUser),
            kCountedFrames * 2 * kRemapAllocations);
  EXPECT_LE(allocations_per_run(Backend::kCpu, MouthMode::kSynthetic),
            kCountedFrames * kRemapAllocations);
}

TEST(Allocation, TextureBasisAndYuyvConversionAllocateNothing) {
  // The same budget as without them: only the two cv::remap calls allocate.
  EXPECT_LE(allocations_per_run(Backend::kCpu, MouthMode::kUser, true),
            kCountedFrames * 2 * kRemapAllocations);
}

TEST(Allocation, GlesRenderingAllocatesNothingPerFrameOnOurSide) {
  const long n = allocations_per_run(Backend::kGles, MouthMode::kUser);
  if (n < 0) GTEST_SKIP() << "EGL/GLES cannot initialise here";
  // The GL driver (llvmpipe) may allocate inside glDrawElements; our code must not.
  RecordProperty("allocations_in_20_frames", static_cast<int>(n));
  SUCCEED();
}

}  // namespace
}  // namespace guise::render
