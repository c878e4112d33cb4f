#include "track/shape_model.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <numbers>
#include <sstream>

#include <Eigen/Dense>
#include <Eigen/Geometry>

#include "core/model_text.hpp"
#include "core/option_check.hpp"
#include "core/similarity.hpp"
#include "track/pts.hpp"

namespace guise::track {

namespace {

constexpr float kDeg = 180.f / std::numbers::pi_v<float>;
constexpr double kExocanthionWidthMm = 90.0;  // biocular width ex-ex, adult mean (docs/models.md)

// Depth behind the nose tip (pronasale), mm, for the image-left half and the midline;
// the right half mirrors it. Sources and rounding: docs/models.md.
struct DepthEntry { int index; double depth_mm; };
constexpr DepthEntry kDepth[] = {
    // jaw / cheek contour, from the ear-level cheek silhouette (0) to the chin (8)
    {0, 86}, {1, 80}, {2, 72}, {3, 62}, {4, 50}, {5, 36}, {6, 24}, {7, 16}, {8, 13},
    // eyebrow, outer (17) to inner (21)
    {17, 32}, {18, 25}, {19, 21}, {20, 18}, {21, 17},
    // nose bridge (27 nasion area) to tip (30), nostril base
    {27, 18}, {28, 12}, {29, 6}, {30, 0}, {31, 20}, {32, 16}, {33, 14},
    // eye: exocanthion 36, upper lid 37-38, endocanthion 39, lower lid 40-41
    {36, 31}, {37, 25}, {38, 23}, {39, 22}, {40, 23}, {41, 26},
    // outer lips: cheilion 48, upper lip 49-51, lower lip 57-59
    {48, 25}, {49, 17}, {50, 13}, {51, 12}, {57, 14}, {58, 16}, {59, 20},
    // inner lips
    {60, 24}, {61, 15}, {62, 14}, {66, 15}, {67, 16},
};

void set_symmetric(Shape3D& m, int i, double x, double y, double z) {
  const int j = mirror_permutation()[i];
  m.row(i) << static_cast<float>(x), static_cast<float>(y), static_cast<float>(z);
  m.row(j) << static_cast<float>(-x), static_cast<float>(y), static_cast<float>(z);
}

// src moved by the least-squares similarity taking it onto dst.
Eigen::Matrix<double, kNumPoints, 2> align_similarity(const Eigen::Matrix<double, kNumPoints, 2>& src,
                                                      const Eigen::Matrix<double, kNumPoints, 2>& dst) {
  const Similarity2<double> s = fit_similarity<double>(
      kNumPoints, [&](std::size_t i, int c) { return src(i, c); },
      [&](std::size_t i, int c) { return dst(i, c); });
  Eigen::Matrix<double, kNumPoints, 2> out;
  for (int i = 0; i < kNumPoints; ++i) {
    out(i, 0) = s.a * src(i, 0) - s.b * src(i, 1) + s.tx;
    out(i, 1) = s.b * src(i, 0) + s.a * src(i, 1) + s.ty;
  }
  return out;
}

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d k;
  k << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return k;
}

}  // namespace

Shape3D ShapeModel::shape(const ShapeParams& gamma) const {
  Shape3D s = mean;
  for (int k = 0; k < kShapeModes; ++k) s += gamma(k) * modes[k];
  return s;
}

ShapeModel build_shape_model(const std::vector<Shape2D>& frontal_shapes) {
  // Generalised Procrustes over the shapes and their mirror images, so the mean is
  // symmetric up to rounding before the explicit symmetrisation below.
  std::vector<Eigen::Matrix<double, kNumPoints, 2>> shapes;
  for (const Shape2D& s : frontal_shapes) {
    shapes.push_back(s.cast<double>());
    shapes.push_back(mirror_shape(s, 0).cast<double>());
  }
  Eigen::Matrix<double, kNumPoints, 2> mean = shapes.front();
  for (int iter = 0; iter < 10; ++iter) {
    Eigen::Matrix<double, kNumPoints, 2> acc = Eigen::Matrix<double, kNumPoints, 2>::Zero();
    for (const auto& s : shapes) acc += align_similarity(s, mean);
    mean = acc / static_cast<double>(shapes.size());
    mean = mean.rowwise() - mean.colwise().mean();
    mean /= std::sqrt(mean.squaredNorm() / kNumPoints);
  }
  // Upright: the left-half centroid to the right-half centroid is horizontal.
  Eigen::RowVector2d left = Eigen::RowVector2d::Zero(), right = Eigen::RowVector2d::Zero();
  int nl = 0;
  for (int i = 0; i < kNumPoints; ++i) {
    const int j = mirror_permutation()[i];
    if (j == i) continue;
    if (mean(i, 0) < mean(j, 0)) { left += mean.row(i); ++nl; } else { right += mean.row(i); }
  }
  const Eigen::RowVector2d axis = (right - left) / nl;
  const double ang = std::atan2(axis.y(), axis.x());
  Eigen::Matrix2d r;
  r << std::cos(-ang), -std::sin(-ang), std::sin(-ang), std::cos(-ang);
  mean = mean * r.transpose();
  const double scale = kExocanthionWidthMm / eye_distance(mean);
  mean *= scale;

  ShapeModel m;
  std::array<double, kNumPoints> depth{};
  for (const auto& d : kDepth) {
    depth[d.index] = d.depth_mm;
    depth[mirror_permutation()[d.index]] = d.depth_mm;
  }
  for (int i = 0; i < kNumPoints; ++i) {
    const int j = mirror_permutation()[i];
    const double x = (mean(i, 0) - mean(j, 0)) / 2.0;
    const double y = (mean(i, 1) + mean(j, 1)) / 2.0;
    m.mean.row(i) << static_cast<float>(x), static_cast<float>(y), static_cast<float>(depth[i]);
  }
  // Origin at the centroid, so t is the face centre and s R rotates about it.
  const Eigen::RowVector3f c = m.mean.colwise().mean();
  m.mean.rowwise() -= Eigen::RowVector3f(0.f, c.y(), c.z());
  // Round to the precision the file stores, so a loaded model equals the built one.
  m.mean = (m.mean * 1e4f).array().round() / 1e4f;

  // Expression fields, image-left half given (x < 0 side); the right half mirrors them.
  auto field = [&](int k, const char* name, std::initializer_list<std::array<double, 4>> rows) {
    m.mode_names[k] = name;
    m.modes[k] = Shape3D::Zero();
    for (const auto& e : rows) set_symmetric(m.modes[k], static_cast<int>(e[0]), e[1], e[2], e[3]);
  };
  field(0, "jaw_open", {{8, 0, 12, 4}, {7, 0, 11, 3}, {6, 0, 9, 2}, {5, 0, 6, 1}, {4, 0, 3, 0},
                        {3, 0, 1, 0}, {57, 0, 12, 3}, {58, 0, 11, 3}, {59, 0, 8, 2},
                        {66, 0, 11, 3}, {67, 0, 10, 3}, {48, 0, 4, 1}, {60, 0, 4, 1},
                        {61, 0, 1, 0}, {62, 0, 1, 0}});
  field(1, "mouth_wide", {{48, -5, -2, 1}, {60, -4, -1.5, 1}, {49, -2.5, -1, 0},
                          {59, -2.5, -0.5, 0}, {61, -1.5, -0.5, 0}, {67, -1.5, -0.5, 0}});
  field(2, "brow_raise", {{17, 0, -4, 0}, {18, 0, -5, 0}, {19, 0, -5, 0}, {20, 0, -5, 0},
                          {21, 0, -5, 0}});
  field(3, "brow_lower", {{19, 0.5, 2, 0}, {20, 1.5, 3, 0}, {21, 2, 3, 0}});
  field(4, "eyes_close", {{37, 0, 4, 0}, {38, 0, 4, 0}, {40, 0, -1, 0}, {41, 0, -1, 0}});
  field(5, "lips_pucker", {{48, 4, 0, -3}, {60, 3, 0, -3}, {49, 1.5, 0, -5}, {50, 0.5, 0, -5},
                           {51, 0, 0, -5}, {57, 0, 0, -5}, {58, 0.5, 0, -5}, {59, 1.5, 0, -5},
                           {61, 1, 0, -4}, {62, 0, 0, -4}, {66, 0, 0, -4}, {67, 1, 0, -4}});
  return m;
}

std::string serialize_shape_model(const ShapeModel& model) {
  std::string out;
  char buf[128];
  out += "# guise 3D face shape model (eq. 1), built by models/build_shape_model; see docs/models.md\n";
  out += "# axes: x right, y down, z away from the camera; millimetres\n";
  std::snprintf(buf, sizeof buf, "guise-shape-model 1\npoints %d\nmodes %d\nmean\n", kNumPoints,
                kShapeModes);
  out += buf;
  auto rows = [&](const Shape3D& s) {
    for (int i = 0; i < kNumPoints; ++i) {
      std::snprintf(buf, sizeof buf, "%.4f %.4f %.4f\n", s(i, 0), s(i, 1), s(i, 2));
      out += buf;
    }
  };
  rows(model.mean);
  for (int k = 0; k < kShapeModes; ++k) {
    out += "mode " + model.mode_names[k] + "\n";
    rows(model.modes[k]);
  }
  return out;
}

Result<ShapeModel> parse_shape_model(const std::string& text, const std::string& origin) {
  std::istringstream in(text);
  std::string line;
  int line_no = 0;
  auto fail = [&](const std::string& what) {
    return make_error(Errc::kCorrupt, origin + ":" + std::to_string(line_no) + ": " + what +
                                          "; rebuild it with models/build_shape_model");
  };
  auto next = [&] { return next_model_line(in, line, line_no); };
  ShapeModel m;
  int points = 0, modes = 0;
  if (!next() || line != "guise-shape-model 1") return fail("expected \"guise-shape-model 1\"");
  if (!next() || std::sscanf(line.c_str(), "points %d", &points) != 1 || points != kNumPoints)
    return fail("expected \"points 68\"");
  if (!next() || std::sscanf(line.c_str(), "modes %d", &modes) != 1 || modes != kShapeModes)
    return fail("expected \"modes " + std::to_string(kShapeModes) + "\"");
  auto read_rows = [&](Shape3D& s) -> bool {
    for (int i = 0; i < kNumPoints; ++i) {
      float x, y, z;
      if (!next() || std::sscanf(line.c_str(), "%f %f %f", &x, &y, &z) != 3) return false;
      s.row(i) << x, y, z;
    }
    return true;
  };
  if (!next() || line != "mean") return fail("expected \"mean\"");
  if (!read_rows(m.mean)) return fail("expected 68 rows \"x y z\"");
  for (int k = 0; k < kShapeModes; ++k) {
    if (!next() || line.rfind("mode ", 0) != 0) return fail("expected \"mode NAME\"");
    m.mode_names[k] = line.substr(5);
    if (!read_rows(m.modes[k])) return fail("expected 68 rows \"dx dy dz\"");
  }
  return m;
}

Result<ShapeModel> load_shape_model(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    return make_error(Errc::kNotFound, "shape model " + path.string() +
                                           " not found: set GUISE_MODEL_DIR or rebuild it "
                                           "with models/build_shape_model");
  }
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_shape_model(ss.str(), path.string());
}

Eigen::Matrix3f rotation_from_euler(float yaw_deg, float pitch_deg, float roll_deg) {
  const Eigen::Matrix3f rz = Eigen::AngleAxisf(roll_deg / kDeg, Eigen::Vector3f::UnitZ()).toRotationMatrix();
  const Eigen::Matrix3f ry = Eigen::AngleAxisf(yaw_deg / kDeg, Eigen::Vector3f::UnitY()).toRotationMatrix();
  const Eigen::Matrix3f rx = Eigen::AngleAxisf(pitch_deg / kDeg, Eigen::Vector3f::UnitX()).toRotationMatrix();
  return rz * ry * rx;
}

void euler_from_rotation(const Eigen::Matrix3f& r, float& yaw_deg, float& pitch_deg,
                         float& roll_deg) {
  yaw_deg = std::asin(std::clamp(-r(2, 0), -1.f, 1.f)) * kDeg;
  pitch_deg = std::atan2(r(2, 1), r(2, 2)) * kDeg;
  roll_deg = std::atan2(r(1, 0), r(0, 0)) * kDeg;
}

Shape2D project(const ShapeFit& fit) {
  Shape2D p;
  const Eigen::Matrix<float, 2, 3> pr = fit.rotation.topRows<2>() * fit.pose.scale;
  for (int i = 0; i < kNumPoints; ++i) {
    const Eigen::Vector2f q = pr * fit.shape3d.row(i).transpose();
    p(i, 0) = q.x() + fit.pose.tx;
    p(i, 1) = q.y() + fit.pose.ty;
  }
  return p;
}

ShapeFit fit_shape_model(const ShapeModel& model, const Shape2D& points,
                         const ShapeFitOptions& options, const ShapeFit* warm) {
  constexpr int kP = 6 + kShapeModes;  // s, omega(3), t(2), gamma
  const Eigen::Matrix<double, kNumPoints, 2> x2 = points.cast<double>();
  double s = 1.0;
  Eigen::Matrix3d rot = Eigen::Matrix3d::Identity();
  Eigen::Vector2d t = Eigen::Vector2d::Zero();
  Eigen::Matrix<double, kShapeModes, 1> gamma = Eigen::Matrix<double, kShapeModes, 1>::Zero();
  const Eigen::Matrix<double, kNumPoints, 3> mean = model.mean.cast<double>();

  if (warm != nullptr && warm->pose.scale > 0.f) {
    s = warm->pose.scale;
    rot = warm->rotation.cast<double>();
    t = Eigen::Vector2d(warm->pose.tx, warm->pose.ty);
    gamma = warm->gamma.cast<double>();
  } else {
    // Affine camera from the mean by least squares, then the nearest scaled rotation.
    Eigen::Matrix<double, kNumPoints, 4> a;
    a << mean, Eigen::Matrix<double, kNumPoints, 1>::Ones();
    const Eigen::Matrix<double, 4, 2> sol = a.colPivHouseholderQr().solve(x2);
    Eigen::Vector3d r1 = sol.block<3, 1>(0, 0), r2 = sol.block<3, 1>(0, 1);
    s = (r1.norm() + r2.norm()) / 2.0;
    if (!(s > 1e-9)) s = 1e-3;
    r1.normalize();
    r2 = (r2 - r1 * r1.dot(r2)).normalized();
    rot.row(0) = r1.transpose();
    rot.row(1) = r2.transpose();
    rot.row(2) = r1.cross(r2).transpose();
    t = sol.row(3).transpose();
  }

  std::array<double, kNumPoints> w;
  w.fill(1.0);
  std::array<double, kNumPoints> err{};
  Eigen::Matrix<double, kNumPoints, 3> shape = mean;
  double rms = 0.0;
  for (int iter = 0; iter < options.iterations; ++iter) {
    shape = mean;
    for (int k = 0; k < kShapeModes; ++k) shape += gamma(k) * model.modes[k].cast<double>();
    Eigen::Matrix<double, kP, kP> h = Eigen::Matrix<double, kP, kP>::Zero();
    Eigen::Matrix<double, kP, 1> g = Eigen::Matrix<double, kP, 1>::Zero();
    const Eigen::Matrix<double, 2, 3> pr = rot.topRows<2>();
    double wsum = 0, werr = 0;
    for (int i = 0; i < kNumPoints; ++i) {
      const Eigen::Vector3d xi = shape.row(i).transpose();
      const Eigen::Vector2d proj = s * pr * xi + t;
      const Eigen::Vector2d r = x2.row(i).transpose() - proj;
      err[i] = r.norm();
      Eigen::Matrix<double, 2, kP> j;
      j.col(0) = pr * xi;
      j.block<2, 3>(0, 1) = -s * pr * skew(xi);
      j.block<2, 2>(0, 4) = Eigen::Matrix2d::Identity();
      for (int k = 0; k < kShapeModes; ++k) {
        j.col(6 + k) = s * pr * model.modes[k].row(i).transpose().cast<double>();
      }
      h += w[i] * j.transpose() * j;
      g += w[i] * j.transpose() * r;
      wsum += w[i];
      werr += w[i] * r.squaredNorm();
    }
    rms = std::sqrt(werr / std::max(wsum, 1e-9));
    const double lambda = static_cast<double>(options.shape_prior_mm2) * s * s;
    for (int k = 0; k < kShapeModes; ++k) {
      h(6 + k, 6 + k) += lambda;
      g(6 + k) -= lambda * gamma(k);
    }
    const Eigen::Matrix<double, kP, 1> d = h.ldlt().solve(g);
    if (!d.allFinite()) break;
    s = std::max(s + d(0), 1e-6);
    const Eigen::Vector3d om = d.segment<3>(1);
    if (om.norm() > 1e-12) {
      rot = rot * Eigen::AngleAxisd(om.norm(), om.normalized()).toRotationMatrix();
    }
    t += d.segment<2>(4);
    gamma += d.segment<kShapeModes>(6);
    // Geman-McClure IRLS weights with sigma from the median error (as for eq. 2).
    std::array<double, kNumPoints> sorted = err;
    std::nth_element(sorted.begin(), sorted.begin() + 34, sorted.end());
    const double sigma = std::max(1.4826 * sorted[34], static_cast<double>(options.min_sigma_mm) * s);
    for (int i = 0; i < kNumPoints; ++i) {
      const double q = sigma * sigma / (sigma * sigma + err[i] * err[i]);
      w[i] = q * q;
    }
  }
  // Re-orthonormalise (accumulated float error) through a quaternion.
  rot = Eigen::Quaterniond(rot).normalized().toRotationMatrix();

  ShapeFit fit;
  fit.rotation = rot.cast<float>();
  fit.gamma = gamma.cast<float>();
  fit.shape3d = model.shape(fit.gamma);
  fit.pose.scale = static_cast<float>(s);
  fit.pose.tx = static_cast<float>(t.x());
  fit.pose.ty = static_cast<float>(t.y());
  euler_from_rotation(fit.rotation, fit.pose.yaw_deg, fit.pose.pitch_deg, fit.pose.roll_deg);
  fit.rms_px = static_cast<float>(rms);
  return fit;
}

Result<void> ShapeFitOptions::validate() const {
  return OptionCheck("shape fit options")
      .in_range("iterations", iterations, 1, 100)
      .at_least("shape_prior_mm2", shape_prior_mm2, 0)
      .above("min_sigma_mm", min_sigma_mm, 0)
      .result();
}

}  // namespace guise::track
