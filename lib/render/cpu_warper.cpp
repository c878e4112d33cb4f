#include "render/cpu_warper.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/core/hal/intrin.hpp>
#include <opencv2/imgproc.hpp>

#include "render/raster.hpp"

namespace guise::render {

namespace {

constexpr float kMovedPx = 0.01f;  // a vertex closer than this to its neutral position is fixed
                                   // (1/3 of remap's 1/32 px step)
// cv::remap's fixed-point maps: INTER_BITS fractional bits per axis.
constexpr int kInterBits = cv::INTER_BITS;
constexpr int kInterTab = 1 << kInterBits;
constexpr float kFar = 16000.f;  // px; beyond any texture, still inside int16 after >> bits


}  // namespace

void CpuWarper::set_mesh(const Mesh& mesh, const cv::Mat& texture) {
  mesh_ = &mesh;
  texture_ = texture;
  ids_.create(mesh.frame, CV_16UC1);
  map_xy_.create(mesh.frame, CV_16SC2);
  map_a_.create(mesh.frame, CV_16UC1);
  inverse_.assign(mesh.triangles.size() + 1, cv::Matx23f(1, 0, 0, 0, 1, 0));
  region_ = {};
}

void CpuWarper::warp(const std::vector<cv::Point2f>& targets, cv::Mat& out) {
  warp(targets, texture_, cv::Rect(), out);
}

void CpuWarper::warp(const std::vector<cv::Point2f>& targets, const cv::Mat& source,
                     cv::Rect changed, cv::Mat& out) {
  const Mesh& mesh = *mesh_;
  const cv::Rect frame(cv::Point(0, 0), mesh.frame);
  // Which triangles move, and where they land.
  cv::Rect2f box;
  bool any = false;
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    const auto& tri = mesh.triangles[t];
    bool moved = false;
    for (int k = 0; k < 3; ++k) {
      const cv::Point2f d = targets[tri[k]] - mesh.vertices[tri[k]];
      moved = moved || std::abs(d.x) > kMovedPx || std::abs(d.y) > kMovedPx;
    }
    if (!moved) continue;
    for (int k = 0; k < 3; ++k) {
      const cv::Point2f p = targets[tri[k]];
      if (!any) {
        box = cv::Rect2f(p, p);
        any = true;
      } else {
        const float x0 = std::min(box.x, p.x), y0 = std::min(box.y, p.y);
        const float x1 = std::max(box.x + box.width, p.x), y1 = std::max(box.y + box.height, p.y);
        box = cv::Rect2f(x0, y0, x1 - x0, y1 - y0);
      }
    }
  }
  region_ = any ? (cv::Rect(cvFloor(box.x) - 1, cvFloor(box.y) - 1, cvCeil(box.width) + 3,
                            cvCeil(box.height) + 3) &
                   frame)
                : cv::Rect();
  // Pixels of unmoved triangles map to themselves (id 0), so a changed part of the
  // source shows wherever the region covers it.
  changed &= frame;
  if (!changed.empty()) region_ = region_.empty() ? changed : (region_ | changed);
  // The static rest: the cached neutral frame, around the region.
  if (region_.empty()) {
    texture_.copyTo(out);
    return;
  }
  const cv::Rect r = region_;
  const cv::Rect rest[4] = {{0, 0, frame.width, r.y},
                            {0, r.y + r.height, frame.width, frame.height - r.y - r.height},
                            {0, r.y, r.x, r.height},
                            {r.x + r.width, r.y, frame.width - r.x - r.width, r.height}};
  for (const auto& q : rest) {
    if (!q.empty()) texture_(q).copyTo(out(q));
  }

  cv::Mat ids = ids_(r);
  zero(ids);
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    const auto& tri = mesh.triangles[t];
    cv::Point2f dst[3], src[3];
    bool moved = false;
    for (int k = 0; k < 3; ++k) {
      dst[k] = targets[tri[k]];
      src[k] = mesh.vertices[tri[k]];
      const cv::Point2f d = dst[k] - src[k];
      moved = moved || std::abs(d.x) > kMovedPx || std::abs(d.y) > kMovedPx;
    }
    if (!moved) continue;
    cv::Matx23f inv;
    if (!affine_between(dst, src, inv)) continue;  // collapsed to a line: covers nothing
    const int id = static_cast<int>(t) + 1;
    // Move the origin to the region's corner so the map below uses region coordinates.
    inv(0, 2) += inv(0, 0) * r.x + inv(0, 1) * r.y;
    inv(1, 2) += inv(1, 0) * r.x + inv(1, 1) * r.y;
    inverse_[id] = inv;
    cv::Point2f local[3];
    for (int k = 0; k < 3; ++k)
      local[k] = dst[k] - cv::Point2f(static_cast<float>(r.x), static_cast<float>(r.y));
    fill_triangle_ids(ids, local, static_cast<std::uint16_t>(id));
  }
  inverse_[0] = cv::Matx23f(1, 0, static_cast<float>(r.x), 0, 1, static_cast<float>(r.y));

  // Per-pixel inverse maps straight in cv::remap's fixed-point form (no convertMaps pass),
  // one run of equal triangle ids at a time so the inner loop has no table look-up.
  const float tab = static_cast<float>(kInterTab);
  for (int y = 0; y < r.height; ++y) {
    const auto* id_row = ids.ptr<std::uint16_t>(y);
    auto* xy = map_xy_.ptr<short>(r.y + y) + 2 * r.x;
    auto* a = map_a_.ptr<std::uint16_t>(r.y + y) + r.x;
    const float fy = static_cast<float>(y);
    for (int x = 0; x < r.width;) {
      const std::uint16_t id = id_row[x];
      int end = x + 1;
      while (end < r.width && id_row[end] == id) ++end;
      const cv::Matx23f& m = inverse_[id];
      const float ax = m(0, 0) * tab, bx = (m(0, 1) * fy + m(0, 2)) * tab;
      const float ay = m(1, 0) * tab, by = (m(1, 1) * fy + m(1, 2)) * tab;
#if CV_SIMD
      {
        const cv::v_float32 vax = cv::vx_setall_f32(ax), vbx = cv::vx_setall_f32(bx);
        const cv::v_float32 vay = cv::vx_setall_f32(ay), vby = cv::vx_setall_f32(by);
        const cv::v_float32 lo = cv::vx_setall_f32(-kFar * tab), hi = cv::vx_setall_f32(kFar * tab);
        const cv::v_int32 frac = cv::vx_setall_s32(kInterTab - 1);
        constexpr int lanes = cv::v_float32::nlanes;
        float ramp[lanes];
        for (int k = 0; k < lanes; ++k) ramp[k] = static_cast<float>(k);
        const cv::v_float32 vramp = cv::vx_load(ramp);
        for (; x + lanes <= end; x += lanes) {
          const cv::v_float32 fx = cv::vx_setall_f32(static_cast<float>(x)) + vramp;
          const cv::v_int32 sx = cv::v_round(cv::v_min(cv::v_max(cv::v_fma(fx, vax, vbx), lo), hi));
          const cv::v_int32 sy = cv::v_round(cv::v_min(cv::v_max(cv::v_fma(fx, vay, vby), lo), hi));
          cv::v_int32 z0, z1;
          cv::v_zip(cv::v_shr<kInterBits>(sx), cv::v_shr<kInterBits>(sy), z0, z1);
          cv::v_store(xy + 2 * x, cv::v_pack(z0, z1));
          cv::v_pack_u_store(a + x, cv::v_shl<kInterBits>(sy & frac) | (sx & frac));
        }
      }
#endif
      for (; x < end; ++x) {
        const float fx = static_cast<float>(x);
        // Clamped so a nearly collapsed triangle cannot overflow the fixed-point maps.
        const int sx = cvRound(std::clamp(ax * fx + bx, -kFar * tab, kFar * tab));
        const int sy = cvRound(std::clamp(ay * fx + by, -kFar * tab, kFar * tab));
        xy[2 * x] = static_cast<short>(sx >> kInterBits);
        xy[2 * x + 1] = static_cast<short>(sy >> kInterBits);
        a[x] =
            static_cast<std::uint16_t>((sy & (kInterTab - 1)) * kInterTab + (sx & (kInterTab - 1)));
      }
    }
  }
  cv::Mat dst = out(r);
  cv::remap(source, dst, map_xy_(r), map_a_(r), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
}

}  // namespace guise::render
