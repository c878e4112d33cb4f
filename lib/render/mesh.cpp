#include "render/mesh.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include <utility>

#include "core/similarity.hpp"

namespace guise::render {

namespace {

constexpr int kRingPoints = 20;
// Ring sizes in units of the landmarks' bounding box: the head ring passes over the
// forehead (brows are the box top), just outside the ears and under the chin; the outer
// ring over the hair and the shoulders.
constexpr float kHeadRingX = 0.76f, kHeadRingY = 0.86f, kHeadRingLift = 0.12f;
constexpr float kOuterRingX = 1.2f, kOuterRingY = 1.35f;
// The outer ring (hair, shoulders) is anchored: the head moves inside it and what lies
// beyond stays still, so the CPU renderer re-renders only the ring's bounding box.
constexpr float kOuterFollow = 0.0f;
constexpr float kBorderFalloff =
    0.35f;                    // x face height: support points this near the edge move less
constexpr int kOutline = 27;  // landmarks 0-26: jaw and brows
constexpr float kMinOutlineWeight =
    0.02f;                            // outline points weighing less do not move a support point
constexpr float kMinSpacing = 0.06f;  // support points closer than this (x face height) are dropped
constexpr float kFrameMargin = 3.0f;  // support points must lie this far inside the frame (px)
constexpr float kCollapsedFacePx = 4.0f;
constexpr float kDuplicateNudgePx = 0.6f;
constexpr int kBorderStepsX = 8, kBorderStepsY = 5;

// Rigid points for the head's similarity: the jaw's ends, the nose, the eye corners.
constexpr std::array<int, 15> kRigid = {
    landmark::kJaw.first, landmark::kJaw.last(), 27, 28, 29, 30, 31, 32, 33, 34, 35,
    landmark::kRightEyeOuter, landmark::kRightEyeInner, landmark::kLeftEyeInner,
    landmark::kLeftEyeOuter};
static_assert(landmark::kNose.first == 27 && landmark::kNose.last() == 35);

bool inner_lip_point(int i) { return landmark::kInnerLips.contains(i); }

}  // namespace

double signed_area2(const std::vector<cv::Point2f>& p, const std::array<int, 3>& t) {
  const cv::Point2f a = p[t[0]], b = p[t[1]], c = p[t[2]];
  return static_cast<double>(b.x - a.x) * (c.y - a.y) -
         static_cast<double>(b.y - a.y) * (c.x - a.x);
}

Result<Mesh> build_mesh(const avatar::Landmarks& framed, cv::Size frame) {
  if (!framed.allFinite()) {
    return make_error(Errc::kInvalidArgument,
                      "avatar landmarks contain NaN or infinity; "
                      "re-annotate the avatar");
  }
  if (frame.width < 2 || frame.height < 2) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("render frame {}x{} is too small", frame.width, frame.height));
  }
  const float left = framed.col(0).minCoeff(), right = framed.col(0).maxCoeff();
  const float top = framed.col(1).minCoeff(), bottom = framed.col(1).maxCoeff();
  const float fw = right - left, fh = bottom - top;
  if (fw < kCollapsedFacePx || fh < kCollapsedFacePx) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("avatar landmarks span {:.1f}x{:.1f} px in the output frame; a "
                                  "face needs at least {} px each way (check the landmarks)",
                                  fw, fh, kCollapsedFacePx));
  }
  Mesh mesh;
  mesh.frame = frame;
  for (int i = 0; i < kNumPoints; ++i) {
    mesh.vertices.emplace_back(framed(i, 0), framed(i, 1));
    mesh.kinds.push_back(VertexKind::kLandmark);
  }
  const float min_spacing = kMinSpacing * std::max(fw, fh);
  auto far_from_all = [&](cv::Point2f q, float d) {
    for (const auto& v : mesh.vertices) {
      if (std::hypot(v.x - q.x, v.y - q.y) < d) return false;
    }
    return true;
  };
  const cv::Point2f centre((left + right) / 2, (top + bottom) / 2 - kHeadRingLift * fh);
  for (int ring = 0; ring < 2; ++ring) {
    const float ax = (ring == 0 ? kHeadRingX : kOuterRingX) * fw;
    const float ay = (ring == 0 ? kHeadRingY : kOuterRingY) * fh;
    for (int k = 0; k < kRingPoints; ++k) {
      const double t = 2 * std::numbers::pi * (k + 0.5 * ring) / kRingPoints;
      const cv::Point2f q(centre.x + ax * static_cast<float>(std::cos(t)),
                          centre.y + ay * static_cast<float>(std::sin(t)));
      if (q.x < kFrameMargin || q.y < kFrameMargin || q.x > frame.width - 1 - kFrameMargin ||
          q.y > frame.height - 1 - kFrameMargin || !far_from_all(q, min_spacing)) {
        continue;
      }
      mesh.vertices.push_back(q);
      mesh.kinds.push_back(ring == 0 ? VertexKind::kHead : VertexKind::kOuter);
    }
  }
  const float x0 = -0.5f, y0 = -0.5f, x1 = frame.width - 0.5f, y1 = frame.height - 0.5f;
  for (int k = 0; k < kBorderStepsX; ++k) {
    const float x = x0 + (x1 - x0) * k / kBorderStepsX;
    mesh.vertices.emplace_back(x, y0);
    mesh.vertices.emplace_back(x1 - (x - x0), y1);
  }
  for (int k = 0; k < kBorderStepsY; ++k) {
    const float y = y0 + (y1 - y0) * k / kBorderStepsY;
    mesh.vertices.emplace_back(x1, y);
    mesh.vertices.emplace_back(x0, y1 - (y - y0));
  }
  mesh.kinds.resize(mesh.vertices.size(), VertexKind::kBorder);
  mesh.mobility.assign(mesh.vertices.size(), 0.f);
  mesh.outline_weights.assign(mesh.vertices.size(), {});
  for (std::size_t i = kNumPoints; i < mesh.vertices.size(); ++i) {
    if (mesh.kinds[i] == VertexKind::kBorder) continue;
    const cv::Point2f v = mesh.vertices[i];
    const float edge = std::min({v.x, v.y, frame.width - 1 - v.x, frame.height - 1 - v.y});
    const float follow = mesh.kinds[i] == VertexKind::kHead ? 1.f : kOuterFollow;
    mesh.mobility[i] = follow * std::clamp(edge / (kBorderFalloff * fh), 0.f, 1.f);
    if (mesh.kinds[i] != VertexKind::kHead) continue;  // hair and shoulders: rigid motion only
    auto& w = mesh.outline_weights[i];
    for (int pass = 0; pass < 2; ++pass) {  // normalise, drop the far outline, renormalise
      float total = 0;
      for (int k = 0; k < kOutline; ++k) {
        if (pass == 0) {
          const float d2 = (v - mesh.vertices[k]).dot(v - mesh.vertices[k]);
          w[k] = 1.f / std::max(d2 * d2, 1e-6f);  // 1/d^4: local
        } else if (w[k] < kMinOutlineWeight) {
          w[k] = 0;
        }
        total += w[k];
      }
      for (auto& x : w) x /= total;
    }
  }

  // Subdiv2D merges coincident points (a closed mouth: 62 on 66); triangulate slightly
  // nudged copies so every vertex keeps its own index. The neutral positions stay exact.
  std::vector<cv::Point2f> tri_pos = mesh.vertices;
  for (std::size_t i = 1; i < tri_pos.size(); ++i) {
    for (int guard = 0; guard < 64; ++guard) {
      bool clash = false;
      for (std::size_t j = 0; j < i && !clash; ++j) {
        clash = std::abs(tri_pos[i].x - tri_pos[j].x) < 0.25f &&
                std::abs(tri_pos[i].y - tri_pos[j].y) < 0.25f;
      }
      if (!clash) break;
      tri_pos[i].y += kDuplicateNudgePx;
    }
  }
  float bx0 = x0, by0 = y0, bx1 = x1, by1 = y1;
  for (const auto& p : tri_pos) {
    bx0 = std::min(bx0, p.x), by0 = std::min(by0, p.y);
    bx1 = std::max(bx1, p.x), by1 = std::max(by1, p.y);
  }
  const cv::Rect bounds(cvFloor(bx0) - 2, cvFloor(by0) - 2, cvCeil(bx1 - bx0) + 5,
                        cvCeil(by1 - by0) + 5);
  std::vector<cv::Vec6f> list;
  try {
    cv::Subdiv2D subdiv(bounds);
    subdiv.insert(tri_pos);
    subdiv.getTriangleList(list);
  } catch (const cv::Exception& e) {
    return make_error(Errc::kInternal,
                      fmt::format("Delaunay triangulation of the avatar failed: {}", e.what()));
  }
  std::map<std::pair<float, float>, int> index;
  for (std::size_t i = 0; i < tri_pos.size(); ++i)
    index[{tri_pos[i].x, tri_pos[i].y}] = static_cast<int>(i);
  std::vector<cv::Point2f> inner;
  for (int i = landmark::kInnerLips.first; i < landmark::kInnerLips.end(); ++i) {
    inner.push_back(mesh.vertices[i]);
  }
  for (const auto& t : list) {
    std::array<int, 3> tri{};
    bool ok = true;
    for (int k = 0; k < 3 && ok; ++k) {
      auto it = index.find({t[2 * k], t[2 * k + 1]});
      ok = it != index.end();
      if (ok) tri[k] = it->second;
    }
    if (!ok) continue;  // a triangle on Subdiv2D's virtual outer vertices
    double area = signed_area2(tri_pos, tri);
    if (area < 0) std::swap(tri[1], tri[2]), area = -area;
    if (area <= 0) continue;
    const bool mouth =
        inner_lip_point(tri[0]) && inner_lip_point(tri[1]) && inner_lip_point(tri[2]) &&
        cv::pointPolygonTest(inner, (tri_pos[tri[0]] + tri_pos[tri[1]] + tri_pos[tri[2]]) / 3,
                             false) >= 0;
    mesh.triangles.push_back(tri);
    mesh.inner_mouth.push_back(mouth ? 1 : 0);
  }
  if (mesh.triangles.size() > 65535) {
    return make_error(Errc::kInternal, "avatar mesh has more than 65535 triangles");
  }
  return mesh;
}

Similarity fit_face_similarity(const avatar::Landmarks& from, const avatar::Landmarks& to) {
  const Similarity2<double> s = fit_similarity<double>(
      kRigid.size(), [&](std::size_t i, int c) { return from(kRigid[i], c); },
      [&](std::size_t i, int c) { return to(kRigid[i], c); });
  return Similarity(static_cast<float>(s.a), static_cast<float>(-s.b), static_cast<float>(s.tx),
                    static_cast<float>(s.b), static_cast<float>(s.a), static_cast<float>(s.ty));
}

void mesh_targets(const Mesh& mesh, const avatar::Landmarks& target,
                  std::vector<cv::Point2f>& out) {
  out.resize(mesh.vertices.size());
  avatar::Landmarks neutral;
  for (int i = 0; i < kNumPoints; ++i) neutral.row(i) << mesh.vertices[i].x, mesh.vertices[i].y;
  const Similarity s = fit_face_similarity(neutral, target);
  auto apply = [&s](cv::Point2f v) {
    return cv::Point2f(s(0, 0) * v.x + s(0, 1) * v.y + s(0, 2),
                       s(1, 0) * v.x + s(1, 1) * v.y + s(1, 2));
  };
  std::array<cv::Point2f, kOutline> residual;
  for (int k = 0; k < kOutline; ++k)
    residual[k] = cv::Point2f(target(k, 0), target(k, 1)) - apply(mesh.vertices[k]);
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    const cv::Point2f v = mesh.vertices[i];
    if (mesh.kinds[i] == VertexKind::kLandmark) {
      out[i] = {target(static_cast<int>(i), 0), target(static_cast<int>(i), 1)};
      continue;
    }
    if (mesh.mobility[i] == 0.f) {
      out[i] = v;
      continue;
    }
    cv::Point2f local(0, 0);
    for (int k = 0; k < kOutline; ++k) local += mesh.outline_weights[i][k] * residual[k];
    out[i] = v + mesh.mobility[i] * (apply(v) - v + local);
  }
}

}  // namespace guise::render
