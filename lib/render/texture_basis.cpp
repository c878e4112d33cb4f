#include "render/texture_basis.hpp"

#include <fmt/format.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <fstream>
#include <numeric>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "core/model_text.hpp"
#include "render/raster.hpp"

namespace guise::render {

namespace {

constexpr int kGridMargin = 2;          // px of the reference grid left round the face
constexpr float kFeatherPx = 3.f;       // the basis fades to 0 over this many grid px at its edge
constexpr int kNeutralFrames = 5;       // frames averaged into the subject's neutral texture
constexpr double kMouthClosedQuantile = 0.25;  // neutral candidates: the least open mouths
// Eq. 18's normal equations get this relative Tikhonov term: the clip has 90 frames of one
// subject, so the fit is kept smooth (picked among 1e-3, 1e-2, 0.1, 0.5 on the held-out frames).
constexpr double kRidge = 0.1;
constexpr float kNeutralEps = 1e-4f;    // |p| below this everywhere: nothing to add
constexpr int kMaxLowSide = 160;        // run-time modes are kept at most this large
constexpr int kValueScale = 100;        // the text form stores 1/100 grey levels

cv::Point2f pt(const avatar::Landmarks& p, int i) { return {p(i, 0), p(i, 1)}; }
float dist(cv::Point2f a, cv::Point2f b) { return static_cast<float>(cv::norm(a - b)); }

// Piecewise-affine warp over \p tris: every pixel of \p out (CV_32F, \p size) inside the
// triangulated \p dst points samples \p src (CV_32F or CV_8U) bilinearly where the same
// triangle of \p src_pts puts it; pixels outside get 0 and ids 0.
void warp_piecewise(const cv::Mat& src, const avatar::Landmarks& src_pts,
                    const avatar::Landmarks& dst_pts, const std::vector<std::array<int, 3>>& tris,
                    cv::Size size, cv::Mat& out, cv::Mat& ids) {
  ids.create(size, CV_16UC1);
  zero(ids);
  std::vector<cv::Matx23f> inv(tris.size() + 1, cv::Matx23f(0, 0, -1e6f, 0, 0, -1e6f));
  for (std::size_t t = 0; t < tris.size(); ++t) {
    cv::Point2f d[3], s[3];
    for (int k = 0; k < 3; ++k) {
      d[k] = pt(dst_pts, tris[t][k]);
      s[k] = pt(src_pts, tris[t][k]);
    }
    if (!affine_between(d, s, inv[t + 1])) continue;
    fill_triangle_ids(ids, d, static_cast<std::uint16_t>(t + 1));
  }
  cv::Mat mx(size, CV_32FC1), my(size, CV_32FC1);
  for (int y = 0; y < size.height; ++y) {
    const auto* id = ids.ptr<std::uint16_t>(y);
    auto* px = mx.ptr<float>(y);
    auto* py = my.ptr<float>(y);
    for (int x = 0; x < size.width; ++x) {
      const cv::Matx23f& m = inv[id[x]];
      px[x] = m(0, 0) * x + m(0, 1) * y + m(0, 2);
      py[x] = m(1, 0) * x + m(1, 1) * y + m(1, 2);
    }
  }
  cv::Mat s32;
  src.convertTo(s32, CV_32F);
  cv::remap(s32, out, mx, my, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  for (int y = 0; y < size.height; ++y) {
    const auto* id = ids.ptr<std::uint16_t>(y);
    auto* o = out.ptr<float>(y);
    for (int x = 0; x < size.width; ++x)
      if (id[x] == 0) o[x] = 0;
  }
}

// Delaunay triangulation of the 68 points (cv::Subdiv2D), triangles counter-clockwise on
// screen, sorted so the result does not depend on Subdiv2D's internal order.
std::vector<std::array<int, 3>> triangulate(const avatar::Landmarks& p, int grid) {
  cv::Subdiv2D sub(cv::Rect(-grid, -grid, 3 * grid, 3 * grid));
  for (int i = 0; i < kNumPoints; ++i) sub.insert(pt(p, i));
  std::vector<cv::Vec6f> list;
  sub.getTriangleList(list);
  std::vector<std::array<int, 3>> tris;
  auto index_of = [&](float x, float y) {
    for (int i = 0; i < kNumPoints; ++i)
      if (p(i, 0) == x && p(i, 1) == y) return i;
    return -1;
  };
  for (const auto& v : list) {
    std::array<int, 3> t{index_of(v[0], v[1]), index_of(v[2], v[3]), index_of(v[4], v[5])};
    if (t[0] < 0 || t[1] < 0 || t[2] < 0) continue;  // a corner of Subdiv2D's outer triangle
    const cv::Point2f a = pt(p, t[0]), b = pt(p, t[1]), c = pt(p, t[2]);
    const float area2 = (b - a).cross(c - a);
    if (std::abs(area2) < 1e-6f) continue;
    if (area2 < 0) std::swap(t[1], t[2]);
    std::rotate(t.begin(), std::min_element(t.begin(), t.end()), t.end());
    tris.push_back(t);
  }
  std::sort(tris.begin(), tris.end());
  return tris;
}

// The neutral shape, rotated so the eye line is horizontal, centred and scaled into the grid.
avatar::Landmarks reference_shape(const avatar::Landmarks& neutral, int grid) {
  const cv::Point2f a = pt(neutral, landmark::kRightEyeOuter), b = pt(neutral, landmark::kLeftEyeOuter);
  const float ang = std::atan2(b.y - a.y, b.x - a.x);
  const float c = std::cos(-ang), s = std::sin(-ang);
  avatar::Landmarks r;
  for (int i = 0; i < kNumPoints; ++i) {
    r(i, 0) = c * neutral(i, 0) - s * neutral(i, 1);
    r(i, 1) = s * neutral(i, 0) + c * neutral(i, 1);
  }
  const float x0 = r.col(0).minCoeff(), x1 = r.col(0).maxCoeff();
  const float y0 = r.col(1).minCoeff(), y1 = r.col(1).maxCoeff();
  const float span = static_cast<float>(grid - 1 - 2 * kGridMargin);
  const float k = span / std::max(x1 - x0, y1 - y0);
  const float ox = kGridMargin + 0.5f * (span - k * (x1 - x0));
  const float oy = kGridMargin + 0.5f * (span - k * (y1 - y0));
  for (int i = 0; i < kNumPoints; ++i) {
    // Rounded to what the text form keeps, so a parsed basis is the trained one.
    r(i, 0) = std::round((ox + k * (r(i, 0) - x0)) * 1000.f) / 1000.f;
    r(i, 1) = std::round((oy + k * (r(i, 1) - y0)) * 1000.f) / 1000.f;
  }
  return r;
}

// Where the basis lives in the grid: inside the triangulation, outside the inner lips and
// the eyes; 0..1, fading out over kFeatherPx at the edge.
cv::Mat support_weight(const TextureBasis& b) {
  cv::Mat inside(b.size, b.size, CV_8UC1, cv::Scalar(0));
  for (const auto& t : b.triangles) {
    std::vector<cv::Point> poly;
    for (int k = 0; k < 3; ++k)
      poly.emplace_back(cvRound(b.reference(t[k], 0)), cvRound(b.reference(t[k], 1)));
    cv::fillConvexPoly(inside, poly, cv::Scalar(255));
  }
  auto cut = [&](PointRange r) {
    std::vector<cv::Point> poly;
    for (int i = r.first; i < r.end(); ++i)
      poly.emplace_back(cvRound(b.reference(i, 0)), cvRound(b.reference(i, 1)));
    cv::fillPoly(inside, std::vector<std::vector<cv::Point>>{poly}, cv::Scalar(0));
  };
  cut(landmark::kInnerLips);
  cut(landmark::kRightEye);
  cut(landmark::kLeftEye);
  cv::Mat d;
  cv::distanceTransform(inside, d, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  cv::Mat w;
  d.convertTo(w, CV_32F, 1.0 / kFeatherPx);
  cv::min(w, 1.0, w);
  return w;
}

// A frame's texture in the grid, photometrically normalised to zero mean and unit spread
// over the support (so lighting changes between frames drop out).
std::vector<double> grid_texture(const TextureSample& s, const TextureBasis& b,
                                 const std::vector<int>& support, cv::Mat& scratch, cv::Mat& ids) {
  warp_piecewise(s.gray, s.points, b.reference, b.triangles, {b.size, b.size}, scratch, ids);
  std::vector<double> v(support.size());
  const auto* p = scratch.ptr<float>(0);
  double mean = 0;
  for (std::size_t i = 0; i < support.size(); ++i) mean += v[i] = p[support[i]];
  mean /= static_cast<double>(v.size());
  double var = 0;
  for (double& x : v) var += (x - mean) * (x - mean);
  const double sd = std::sqrt(var / static_cast<double>(v.size())) + 1e-9;
  for (double& x : v) x = (x - mean) / sd;
  return v;
}

}  // namespace

const std::array<std::string_view, kTextureParams>& texture_param_names() {
  static const std::array<std::string_view, kTextureParams> names = {
      "mouth_open", "mouth_width", "brow_raise", "eye_open", "mouth_corners_up"};
  return names;
}

TextureParams expression_measures(const avatar::Landmarks& p) {
  using namespace landmark;
  const cv::Point2f a = pt(p, kRightEyeOuter), b = pt(p, kLeftEyeOuter);
  const float iod = std::max(dist(a, b), 1e-3f);
  const cv::Point2f u = (b - a) * (1.f / iod);
  const cv::Point2f n(-u.y, u.x);  // across the eye line, towards the chin
  auto across = [&](cv::Point2f v) { return v.dot(n) / iod; };
  TextureParams m{};
  m[0] = (dist(pt(p, 61), pt(p, 67)) + dist(pt(p, 62), pt(p, 66)) + dist(pt(p, 63), pt(p, 65))) /
         (3 * iod);
  m[1] = dist(pt(p, kMouthRight), pt(p, kMouthLeft)) / iod;
  cv::Point2f eye_r(0, 0), eye_l(0, 0);
  for (int i = kRightEye.first; i < kRightEye.end(); ++i) eye_r += pt(p, i) * (1.f / 6);
  for (int i = kLeftEye.first; i < kLeftEye.end(); ++i) eye_l += pt(p, i) * (1.f / 6);
  float brow = 0;
  for (int i = kRightBrow.first; i < kRightBrow.end(); ++i) brow += across(eye_r - pt(p, i));
  for (int i = kLeftBrow.first; i < kLeftBrow.end(); ++i) brow += across(eye_l - pt(p, i));
  m[2] = brow / 10;
  m[3] = (dist(pt(p, 37), pt(p, 41)) + dist(pt(p, 38), pt(p, 40)) + dist(pt(p, 43), pt(p, 47)) +
          dist(pt(p, 44), pt(p, 46))) /
         (4 * iod);
  // Corners against the nose base: the jaw opening hardly moves them, a smile lifts them.
  m[4] = across(pt(p, kNoseBase) - (pt(p, kMouthRight) + pt(p, kMouthLeft)) * 0.5f);
  return m;
}

TextureParams texture_params(const avatar::Landmarks& points, const TextureParams& neutral) {
  TextureParams m = expression_measures(points);
  for (int k = 0; k < kTextureParams; ++k) m[k] -= neutral[k];
  return m;
}

TextureBasis train_texture_basis(const std::vector<TextureSample>& train,
                                 const std::vector<TextureSample>& held_out,
                                 TextureTrainingReport* report, int grid) {
  TextureBasis b;
  b.size = grid;
  if (train.size() < static_cast<std::size_t>(kTextureParams + kNeutralFrames)) return b;
  const std::size_t n = train.size();
  std::vector<TextureParams> m(n);
  for (std::size_t i = 0; i < n; ++i) m[i] = expression_measures(train[i].points);

  // The subject's neutral: among the frames with the least open mouths, those closest (in
  // units of each measure's spread) to their median shape.
  std::vector<float> open(n);
  for (std::size_t i = 0; i < n; ++i) open[i] = m[i][0];
  std::vector<float> sorted = open;
  std::sort(sorted.begin(), sorted.end());
  const float open_max = sorted[static_cast<std::size_t>(kMouthClosedQuantile * (n - 1))];
  std::vector<int> calm;
  for (std::size_t i = 0; i < n; ++i)
    if (open[i] <= open_max) calm.push_back(static_cast<int>(i));
  TextureParams med{}, spread{};
  for (int k = 0; k < kTextureParams; ++k) {
    std::vector<float> v;
    for (int i : calm) v.push_back(m[i][k]);
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    med[k] = v[v.size() / 2];
    std::vector<float> all;
    for (std::size_t i = 0; i < n; ++i) all.push_back(std::abs(m[i][k] - med[k]));
    std::nth_element(all.begin(), all.begin() + all.size() / 2, all.end());
    spread[k] = std::max(all[all.size() / 2], 1e-4f);
  }
  std::vector<std::pair<float, int>> score;
  for (int i : calm) {
    float s = 0;
    for (int k = 0; k < kTextureParams; ++k) s += std::pow((m[i][k] - med[k]) / spread[k], 2.f);
    score.emplace_back(s, i);
  }
  std::sort(score.begin(), score.end());
  const int nn = std::min<int>(kNeutralFrames, static_cast<int>(score.size()));
  std::vector<int> neutral_idx;
  for (int j = 0; j < nn; ++j) neutral_idx.push_back(score[j].second);
  std::sort(neutral_idx.begin(), neutral_idx.end());

  // The reference frame: the first neutral frame's shape.
  b.reference = reference_shape(train[neutral_idx.front()].points, grid);
  b.triangles = triangulate(b.reference, grid);
  const cv::Mat weight = support_weight(b);
  std::vector<int> support;
  for (int i = 0; i < grid * grid; ++i)
    if (weight.ptr<float>(0)[i] > 0) support.push_back(i);
  const std::size_t px = support.size();

  cv::Mat scratch, ids;
  TextureParams neutral_m{};
  Eigen::VectorXd neutral_t = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(px));
  for (int i : neutral_idx) {
    const auto t = grid_texture(train[i], b, support, scratch, ids);
    for (std::size_t j = 0; j < px; ++j) neutral_t[static_cast<Eigen::Index>(j)] += t[j] / nn;
    for (int k = 0; k < kTextureParams; ++k) neutral_m[k] += m[i][k] / nn;
  }
  // Grey levels per normalised unit: the neutral frames' mean spread, so the basis is in
  // grey levels of a face of that contrast.
  double grey = 0;
  for (int i : neutral_idx) {
    warp_piecewise(train[i].gray, train[i].points, b.reference, b.triangles, {grid, grid}, scratch,
                   ids);
    double mean = 0, var = 0;
    for (int j : support) mean += scratch.ptr<float>(0)[j];
    mean /= static_cast<double>(px);
    for (int j : support) var += std::pow(scratch.ptr<float>(0)[j] - mean, 2);
    grey += std::sqrt(var / static_cast<double>(px)) / nn;
  }

  auto differences = [&](const std::vector<TextureSample>& set, Eigen::MatrixXd& P,
                         Eigen::MatrixXd& D) {
    P.resize(static_cast<Eigen::Index>(set.size()), kTextureParams);
    D.resize(static_cast<Eigen::Index>(set.size()), static_cast<Eigen::Index>(px));
    for (std::size_t i = 0; i < set.size(); ++i) {
      const auto p = texture_params(set[i].points, neutral_m);
      for (int k = 0; k < kTextureParams; ++k) P(static_cast<Eigen::Index>(i), k) = p[k];
      const auto t = grid_texture(set[i], b, support, scratch, ids);
      for (std::size_t j = 0; j < px; ++j)
        D(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) =
            grey * (t[j] - neutral_t[static_cast<Eigen::Index>(j)]);
    }
  };
  Eigen::MatrixXd P, D;
  differences(train, P, D);
  // Eq. 18: min_A sum_i || A p_i - (t_i - t_bar) ||^2, ridge-stabilised.
  Eigen::MatrixXd G = P.transpose() * P;
  G.diagonal().array() += kRidge * G.trace() / kTextureParams;
  const Eigen::MatrixXd A = G.ldlt().solve(P.transpose() * D);  // K x px

  for (int k = 0; k < kTextureParams; ++k) {
    b.modes[k] = cv::Mat(grid, grid, CV_32F, cv::Scalar(0));
    auto* dst = b.modes[k].ptr<float>(0);
    for (std::size_t j = 0; j < px; ++j) {
      const double v = A(k, static_cast<Eigen::Index>(j)) * weight.ptr<float>(0)[support[j]];
      dst[support[j]] = static_cast<float>(std::round(v * kValueScale)) / kValueScale;
    }
  }
  if (report) {
    report->train_frames = static_cast<int>(n);
    report->held_out_frames = static_cast<int>(held_out.size());
    report->neutral_frames = neutral_idx;
    auto mse = [&](const Eigen::MatrixXd& Pm, const Eigen::MatrixXd& Dm, double& zero,
                   double& model) {
      zero = model = 0;
      if (Dm.rows() == 0) return;
      Eigen::MatrixXd Aq(kTextureParams, static_cast<Eigen::Index>(px));
      for (int k = 0; k < kTextureParams; ++k)
        for (std::size_t j = 0; j < px; ++j)
          Aq(k, static_cast<Eigen::Index>(j)) = b.modes[k].ptr<float>(0)[support[j]];
      zero = Dm.squaredNorm() / static_cast<double>(Dm.size());
      model = (Dm - Pm * Aq).squaredNorm() / static_cast<double>(Dm.size());
    };
    mse(P, D, report->train_mse_zero, report->train_mse_model);
    Eigen::MatrixXd Ph, Dh;
    differences(held_out, Ph, Dh);
    mse(Ph, Dh, report->held_out_mse_zero, report->held_out_mse_model);
  }
  return b;
}

std::string serialize_texture_basis(const TextureBasis& b) {
  std::string out;
  out += "# guise texture basis (seed eq. 17-18), built by models/train_texture_basis; see "
         "docs/models.md\n";
  out += "# grayscale change per unit shape parameter, 1/100 grey levels, reference grid rows\n";
  out += fmt::format("guise-texture-basis 1\nsize {}\nparams {}\nreference\n", b.size,
                     kTextureParams);
  for (int i = 0; i < kNumPoints; ++i) {
    out += fmt::format("{:.3f} {:.3f}\n", b.reference(i, 0), b.reference(i, 1));
  }
  out += fmt::format("triangles {}\n", b.triangles.size());
  for (const auto& t : b.triangles) out += fmt::format("{} {} {}\n", t[0], t[1], t[2]);
  for (int k = 0; k < kTextureParams; ++k) {
    out += fmt::format("mode {}\n", texture_param_names()[k]);
    for (int y = 0; y < b.size; ++y) {
      const auto* row = b.modes[k].ptr<float>(y);
      for (int x = 0; x < b.size; ++x) {
        if (x) out += ' ';
        out += fmt::format("{}", static_cast<long>(std::lround(row[x] * kValueScale)));
      }
      out += '\n';
    }
  }
  return out;
}

Result<TextureBasis> parse_texture_basis(const std::string& text, const std::string& origin) {
  std::istringstream in(text);
  std::string line;
  int line_no = 0;
  auto fail = [&](const std::string& what) {
    return make_error(Errc::kCorrupt, fmt::format("{}:{}: {}; rebuild it with "
                                                  "models/train_texture_basis (docs/models.md)",
                                                  origin, line_no, what));
  };
  auto next = [&] { return next_model_line(in, line, line_no); };
  TextureBasis b;
  int params = 0;
  if (!next() || line != "guise-texture-basis 1") return fail("expected 'guise-texture-basis 1'");
  if (!next() || std::sscanf(line.c_str(), "size %d", &b.size) != 1 || b.size < 8 || b.size > 1024)
    return fail("expected 'size N' (8..1024)");
  if (!next() || std::sscanf(line.c_str(), "params %d", &params) != 1 || params != kTextureParams)
    return fail(fmt::format("expected 'params {}'", kTextureParams));
  if (!next() || line != "reference") return fail("expected 'reference'");
  for (int i = 0; i < kNumPoints; ++i) {
    float x = 0, y = 0;
    if (!next() || std::sscanf(line.c_str(), "%f %f", &x, &y) != 2 || !std::isfinite(x) ||
        !std::isfinite(y))
      return fail(fmt::format("expected reference point {} as 'x y'", i));
    b.reference(i, 0) = x;
    b.reference(i, 1) = y;
  }
  int count = 0;
  if (!next() || std::sscanf(line.c_str(), "triangles %d", &count) != 1 || count < 1 || count > 200)
    return fail("expected 'triangles N' (1..200)");
  for (int t = 0; t < count; ++t) {
    std::array<int, 3> tri{};
    if (!next() || std::sscanf(line.c_str(), "%d %d %d", &tri[0], &tri[1], &tri[2]) != 3 ||
        std::any_of(tri.begin(), tri.end(), [](int v) { return v < 0 || v >= kNumPoints; }))
      return fail("expected a triangle of three point indices 0..67");
    b.triangles.push_back(tri);
  }
  for (int k = 0; k < kTextureParams; ++k) {
    if (!next() || line != fmt::format("mode {}", texture_param_names()[k]))
      return fail(fmt::format("expected 'mode {}'", texture_param_names()[k]));
    b.modes[k] = cv::Mat(b.size, b.size, CV_32F);
    for (int y = 0; y < b.size; ++y) {
      if (!next()) return fail("the file ends inside a mode");
      const char* s = line.c_str();
      auto* row = b.modes[k].ptr<float>(y);
      for (int x = 0; x < b.size; ++x) {
        char* end = nullptr;
        const long v = std::strtol(s, &end, 10);
        if (end == s) return fail(fmt::format("expected {} integers in this row", b.size));
        row[x] = static_cast<float>(v) / kValueScale;
        s = end;
      }
    }
  }
  return b;
}

Result<TextureBasis> load_texture_basis(const std::filesystem::path& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) {
    return make_error(Errc::kNotFound,
                      fmt::format("cannot read the texture basis {}; build it with "
                                  "models/train_texture_basis or set render.texture_weight = 0",
                                  path.string()));
  }
  std::stringstream ss;
  ss << f.rdbuf();
  return parse_texture_basis(ss.str(), path.string());
}

void TextureSynth::prepare(const TextureBasis& basis, const avatar::Landmarks& framed,
                           cv::Size frame) {
  box_ = {};
  neutral_ = expression_measures(framed);
  last_ = {};
  if (basis.size == 0 || basis.triangles.empty() || basis.modes[0].empty()) return;
  const float x0 = framed.col(0).minCoeff(), x1 = framed.col(0).maxCoeff();
  const float y0 = framed.col(1).minCoeff(), y1 = framed.col(1).maxCoeff();
  cv::Rect box(cvFloor(x0) - 1, cvFloor(y0) - 1, cvCeil(x1 - x0) + 3, cvCeil(y1 - y0) + 3);
  box &= cv::Rect(cv::Point(0, 0), frame);
  if (box.width < 4 || box.height < 4) return;
  step_ = std::max(1, (std::max(box.width, box.height) + kMaxLowSide - 1) / kMaxLowSide);
  const cv::Size low((box.width + step_ - 1) / step_, (box.height + step_ - 1) / step_);
  // Low-res pixel centre (u, v) sits at box + (u + 0.5) * step - 0.5 in the texture, which
  // is where cv::resize's bilinear up-sampling puts it.
  avatar::Landmarks local;
  for (int i = 0; i < kNumPoints; ++i) {
    local(i, 0) = (framed(i, 0) - static_cast<float>(box.x) + 0.5f) / static_cast<float>(step_) - 0.5f;
    local(i, 1) = (framed(i, 1) - static_cast<float>(box.y) + 0.5f) / static_cast<float>(step_) - 0.5f;
  }
  cv::Mat ids;
  for (int k = 0; k < kTextureParams; ++k) {
    warp_piecewise(basis.modes[k], basis.reference, local, basis.triangles, low, modes_[k], ids);
  }
  low_.create(low, CV_32F);
  row_.assign(static_cast<std::size_t>(low.width), 0.f);
  // Bilinear up-sampling taps (cv::resize's centre convention, clamped at the edges),
  // precomputed so apply() allocates nothing.
  auto taps = [&](int n, int n_low, std::vector<Tap>& out) {
    out.resize(static_cast<std::size_t>(n));
    for (int i = 0; i < n; ++i) {
      const float src = (static_cast<float>(i) + 0.5f) / static_cast<float>(step_) - 0.5f;
      const int i0 = std::clamp(cvFloor(src), 0, n_low - 1);
      const int i1 = std::min(i0 + 1, n_low - 1);
      const float w = std::clamp(src - static_cast<float>(i0), 0.f, 1.f);
      out[static_cast<std::size_t>(i)] = {i0, i1, w};
    }
  };
  taps(box.width, low.width, xtaps_);
  taps(box.height, low.height, ytaps_);
  box_ = box;
}

bool TextureSynth::apply(const avatar::Landmarks& target, float weight, const cv::Mat& texture,
                         cv::Mat& textured) {
  if (box_.empty()) return false;
  last_ = texture_params(target, neutral_);
  if (!(weight > 0)) return false;
  float wp[kTextureParams];
  bool any = false;
  for (int k = 0; k < kTextureParams; ++k) {
    wp[k] = weight * last_[k];
    any = any || std::abs(last_[k]) > kNeutralEps;
  }
  if (!any) return false;
  for (int y = 0; y < low_.rows; ++y) {
    auto* d = low_.ptr<float>(y);
    const float* m[kTextureParams];
    for (int k = 0; k < kTextureParams; ++k) m[k] = modes_[k].ptr<float>(y);
    for (int x = 0; x < low_.cols; ++x) {
      float v = 0;
      for (int k = 0; k < kTextureParams; ++k) v += wp[k] * m[k][x];
      d[x] = v;
    }
  }
  for (int y = 0; y < box_.height; ++y) {
    const Tap& ty = ytaps_[static_cast<std::size_t>(y)];
    const auto* r0 = low_.ptr<float>(ty.i0);
    const auto* r1 = low_.ptr<float>(ty.i1);
    for (int u = 0; u < low_.cols; ++u) row_[u] = r0[u] + ty.w * (r1[u] - r0[u]);
    const auto* s = texture.ptr<cv::Vec3b>(box_.y + y) + box_.x;
    auto* o = textured.ptr<cv::Vec3b>(box_.y + y) + box_.x;
    for (int x = 0; x < box_.width; ++x) {
      const Tap& tx = xtaps_[static_cast<std::size_t>(x)];
      const int dv = cvRound(row_[tx.i0] + tx.w * (row_[tx.i1] - row_[tx.i0]));
      o[x][0] = cv::saturate_cast<uchar>(s[x][0] + dv);
      o[x][1] = cv::saturate_cast<uchar>(s[x][1] + dv);
      o[x][2] = cv::saturate_cast<uchar>(s[x][2] + dv);
    }
  }
  return true;
}

}  // namespace guise::render
