#include "eval/quality.hpp"

#include <dlib/image_processing/frontal_face_detector.h>
#include <dlib/image_processing/shape_predictor.h>
#include <dlib/serialize.h>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <exception>
#include <opencv2/imgproc.hpp>

#include "io/open.hpp"
#include "render/avatar_renderer.hpp"
#include "track/dlib_view.hpp"
#include "track/pupils.hpp"

namespace guise::eval {

namespace {
// Frames shorter than this are upscaled (by a whole factor) before detection, so that
// the carphone face (44 px of 144 rows) reaches well past dlib's 80 px HOG window: at 3x
// the detector finds 116 of its 120 frames, at 2x 115.
constexpr int kMinDetectRows = 432;
// The face is measured resampled so its detector box is this many pixels wide, with this
// fraction of the box as context on each side.
constexpr double kMeasureSide = 200.0;
constexpr double kMeasureMargin = 0.25;
constexpr double kSsimC1 = (0.01 * 255) * (0.01 * 255);
constexpr double kSsimC2 = (0.03 * 255) * (0.03 * 255);
constexpr double kFlatStdDev = 1e-3;

Eigen::Vector2f pt(const track::Shape2D& p, int i) { return p.row(i).transpose(); }

Eigen::Vector2f mean_of(const track::Shape2D& p, int first, int count) {
  Eigen::Vector2f m = Eigen::Vector2f::Zero();
  for (int i = first; i < first + count; ++i) m += pt(p, i);
  return m / static_cast<float>(count);
}

cv::Rect clip(cv::Rect r, const cv::Mat& m) { return r & cv::Rect(0, 0, m.cols, m.rows); }

cv::Mat grey(const cv::Mat& m) {
  if (m.channels() == 1) return m;
  cv::Mat g;
  cv::cvtColor(m, g, cv::COLOR_BGR2GRAY);
  return g;
}
}  // namespace

Features features_of(const cv::Mat& gray, const track::Shape2D& p) {
  Features f;
  f.found = true;
  f.points = p;
  const Eigen::Vector2f le = mean_of(p, 36, 6), re = mean_of(p, 42, 6);
  const float iod = std::max(1e-3f, (re - le).norm());
  f.mouth = ((pt(p, 61) - pt(p, 67)).norm() + (pt(p, 62) - pt(p, 66)).norm() +
             (pt(p, 63) - pt(p, 65)).norm()) /
            (3.f * iod);
  f.roll_deg = static_cast<float>(std::atan2(re.y() - le.y(), re.x() - le.x()) * 180.0 / CV_PI);
  const float a = (pt(p, 30) - pt(p, 1)).norm(), b = (pt(p, 30) - pt(p, 15)).norm();
  f.yaw = (a - b) / std::max(1e-3f, a + b);
  const track::EyeState e0 = track::estimate_eye(gray, p, 0);
  const track::EyeState e1 = track::estimate_eye(gray, p, 1);
  f.eyes = 0.5f * (e0.openness + e1.openness);
  // Eye 0's frame runs from its outer corner (36) towards image right, eye 1's (45)
  // towards image left: 1 - x turns the second into the same direction.
  f.gaze_ok = e0.pupil_ok && e1.pupil_ok;
  f.gaze = 0.5f * (e0.pupil_rel.x() + (1.f - e1.pupil_rel.x()));

  std::vector<cv::Point> poly;
  for (int i = landmark::kInnerLips.first; i < landmark::kInnerLips.end(); ++i) poly.emplace_back(cvRound(p(i, 0)), cvRound(p(i, 1)));
  const cv::Rect r = clip(cv::boundingRect(poly), gray);
  if (r.area() > 0) {
    cv::Mat mask(r.size(), CV_8UC1, cv::Scalar(0));
    for (auto& q : poly) q -= r.tl();
    // fillPoly also draws the outline, so a closed mouth still measures its lip line.
    cv::fillPoly(mask, std::vector<std::vector<cv::Point>>{poly}, cv::Scalar(255));
    if (cv::countNonZero(mask) > 0)
      f.darkness = 255.f - static_cast<float>(cv::mean(gray(r), mask)[0]);
  }
  return f;
}

struct Landmarker::Impl {
  dlib::frontal_face_detector detector = dlib::get_frontal_face_detector();
  dlib::shape_predictor predictor;
  cv::Mat gray, up, crop;
};

Landmarker::Landmarker(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Landmarker::~Landmarker() = default;

Result<std::unique_ptr<Landmarker>> Landmarker::load(const std::filesystem::path& path) {
  auto impl = std::make_unique<Impl>();
  try {
    dlib::deserialize(path.string()) >> impl->predictor;
  } catch (const std::exception& e) {
    return make_error(Errc::kNotFound,
                      fmt::format("face landmark model {} cannot be read ({}): install it with "
                                  "`apt-get install libdlib-data`",
                                  path.string(), e.what()));
  }
  if (impl->predictor.num_parts() != track::kNumPoints) {
    return make_error(Errc::kCorrupt, fmt::format("{} has {} parts, not 68", path.string(),
                                                  impl->predictor.num_parts()));
  }
  return std::make_unique<Landmarker>(std::move(impl));
}

Features Landmarker::measure(const cv::Mat& bgr) {
  Impl& m = *impl_;
  cv::cvtColor(bgr, m.gray, cv::COLOR_BGR2GRAY);
  const int k = std::max(1, (kMinDetectRows + m.gray.rows - 1) / std::max(1, m.gray.rows));
  if (k > 1) {
    cv::resize(m.gray, m.up, cv::Size(), k, k, cv::INTER_LINEAR);
  } else {
    m.up = m.gray;
  }
  const track::detail::GrayView view(m.up);
  const std::vector<dlib::rectangle> dets = m.detector(view);
  if (dets.empty()) return {};
  const auto best = std::max_element(
      dets.begin(), dets.end(), [](const auto& a, const auto& b) { return a.area() < b.area(); });
  // The predictor and eq. 19 see the face resampled to kMeasureSide (dlib returns whole
  // pixels, coarse on a 44 px face; a 5 px eye holds too few pixels to weigh).
  const double side = std::max<double>(1.0, best->width()) / k;
  const double z = kMeasureSide / side;
  const double bx = best->left() / static_cast<double>(k),
               by = best->top() / static_cast<double>(k);
  const double ox = bx - kMeasureMargin * side, oy = by - kMeasureMargin * side;
  const int crop = static_cast<int>(std::lround(kMeasureSide * (1 + 2 * kMeasureMargin)));
  const cv::Matx23d a(z, 0, -z * ox, 0, z, -z * oy);
  cv::warpAffine(m.gray, m.crop, a, cv::Size(crop, crop), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  const track::detail::GrayView crop_view(m.crop);
  const long c0 = std::lround(kMeasureMargin * kMeasureSide);
  const dlib::rectangle box(c0, c0, c0 + static_cast<long>(kMeasureSide) - 1,
                            c0 + static_cast<long>(kMeasureSide) - 1);
  const dlib::full_object_detection shape = m.predictor(crop_view, box);
  track::Shape2D crop_points;
  for (int i = 0; i < track::kNumPoints; ++i) {
    crop_points(i, 0) = static_cast<float>(shape.part(i).x());
    crop_points(i, 1) = static_cast<float>(shape.part(i).y());
  }
  Features f = features_of(m.crop, crop_points);
  for (int i = 0; i < track::kNumPoints; ++i) {
    f.points(i, 0) = static_cast<float>(crop_points(i, 0) / z + ox);
    f.points(i, 1) = static_cast<float>(crop_points(i, 1) / z + oy);
  }
  f.box = cv::Rect(static_cast<int>(std::lround(bx)), static_cast<int>(std::lround(by)),
                   static_cast<int>(std::lround(side)), static_cast<int>(std::lround(side)));
  return f;
}

double pearson(const std::vector<double>& a, const std::vector<double>& b) {
  const std::size_t n = std::min(a.size(), b.size());
  if (n < 3) return 0;
  double ma = 0, mb = 0;
  for (std::size_t i = 0; i < n; ++i) ma += a[i], mb += b[i];
  ma /= n, mb /= n;
  double sab = 0, saa = 0, sbb = 0;
  for (std::size_t i = 0; i < n; ++i) {
    sab += (a[i] - ma) * (b[i] - mb);
    saa += (a[i] - ma) * (a[i] - ma);
    sbb += (b[i] - mb) * (b[i] - mb);
  }
  if (saa <= 1e-12 || sbb <= 1e-12) return 0;
  return sab / std::sqrt(saa * sbb);
}

Scores compare(const std::vector<Features>& driver, const std::vector<Features>& output) {
  Scores s;
  s.frames = static_cast<int>(output.size());
  std::vector<double> dm, om, de, oe, dr, orl, dy, oy, dg, og, odark;
  for (std::size_t i = 0; i < output.size(); ++i) {
    if (output[i].found) ++s.found;
    if (i >= driver.size() || !driver[i].found || !output[i].found) continue;
    const Features& d = driver[i];
    const Features& o = output[i];
    ++s.paired;
    dm.push_back(d.mouth), om.push_back(o.mouth);
    de.push_back(d.eyes), oe.push_back(o.eyes);
    dr.push_back(d.roll_deg), orl.push_back(o.roll_deg);
    dy.push_back(d.yaw), oy.push_back(o.yaw);
    odark.push_back(o.darkness);
    if (d.gaze_ok && o.gaze_ok) dg.push_back(d.gaze), og.push_back(o.gaze);
  }
  s.mouth = pearson(dm, om);
  s.eyes = pearson(de, oe);
  s.roll = pearson(dr, orl);
  s.yaw = pearson(dy, oy);
  s.gaze = pearson(dg, og);
  s.darkness = pearson(dm, odark);
  return s;
}

double psnr(const cv::Mat& a, const cv::Mat& b, cv::Rect box) {
  box = clip(box, a) & cv::Rect(0, 0, b.cols, b.rows);
  if (box.area() == 0) return 0;
  cv::Mat ga = grey(a)(box), gb = grey(b)(box);
  cv::Mat fa, fb;
  ga.convertTo(fa, CV_64F);
  gb.convertTo(fb, CV_64F);
  const double mse = cv::mean((fa - fb).mul(fa - fb))[0];
  return mse <= 1e-12 ? 100.0 : 10.0 * std::log10(255.0 * 255.0 / mse);
}

double ssim(const cv::Mat& a, const cv::Mat& b, cv::Rect box) {
  box = clip(box, a) & cv::Rect(0, 0, b.cols, b.rows);
  if (box.area() == 0) return 0;
  cv::Mat x, y;
  grey(a).convertTo(x, CV_64F);
  grey(b).convertTo(y, CV_64F);
  auto blur = [](const cv::Mat& m) {
    cv::Mat r;
    cv::GaussianBlur(m, r, cv::Size(11, 11), 1.5, 1.5, cv::BORDER_REFLECT);
    return r;
  };
  const cv::Mat mx = blur(x), my = blur(y);
  const cv::Mat sxx = blur(x.mul(x)) - mx.mul(mx);
  const cv::Mat syy = blur(y.mul(y)) - my.mul(my);
  const cv::Mat sxy = blur(x.mul(y)) - mx.mul(my);
  const cv::Mat num = (2 * mx.mul(my) + kSsimC1).mul(2 * sxy + kSsimC2);
  const cv::Mat den = (mx.mul(mx) + my.mul(my) + kSsimC1).mul(sxx + syy + kSsimC2);
  cv::Mat map;
  cv::divide(num, den, map);
  return cv::mean(map(box))[0];
}

namespace {
// Marks in \p hit the pixels of \p g (CV_8UC1) on smeared runs along its rows.
void smeared_rows(const cv::Mat& g, cv::Mat& hit) {
  const int w = g.cols, h = g.rows;
  if (w < kSmearRun || h < 3) return;
  std::vector<int> across(static_cast<std::size_t>(w) + 1);
  std::vector<int> lo, hi;  // monotonic deques (indices) of the window's min and max
  lo.reserve(static_cast<std::size_t>(w));
  hi.reserve(static_cast<std::size_t>(w));
  for (int y = 1; y + 1 < h; ++y) {
    const uchar* row = g.ptr<uchar>(y);
    const uchar* up = g.ptr<uchar>(y - 1);
    const uchar* down = g.ptr<uchar>(y + 1);
    across[0] = 0;
    for (int x = 0; x < w; ++x) across[x + 1] = across[x] + std::abs(down[x] - up[x]);
    lo.clear();
    hi.clear();
    std::size_t lo_head = 0, hi_head = 0;
    int marked_to = -1;  // pixels up to here are marked already
    uchar* out = hit.ptr<uchar>(y);
    for (int x = 0; x < w; ++x) {
      while (lo.size() > lo_head && row[lo.back()] >= row[x]) lo.pop_back();
      lo.push_back(x);
      while (hi.size() > hi_head && row[hi.back()] <= row[x]) hi.pop_back();
      hi.push_back(x);
      const int start = x - kSmearRun + 1;
      if (start < 0) continue;
      while (lo[lo_head] < start) ++lo_head;
      while (hi[hi_head] < start) ++hi_head;
      if (row[hi[hi_head]] - row[lo[lo_head]] > kSmearFlat) continue;
      // Across the run: |down - up| per pixel, mean over the run.
      const double mean_across = (across[x + 1] - across[start]) / static_cast<double>(kSmearRun);
      if (mean_across < kSmearAcross) continue;
      for (int k = std::max(start, marked_to + 1); k <= x; ++k) out[k] = 1;
      marked_to = x;
    }
  }
}
}  // namespace

double smear_share(const cv::Mat& bgr) {
  if (bgr.empty()) return 0;
  cv::Mat g;
  if (bgr.channels() == 3) {
    cv::cvtColor(bgr, g, cv::COLOR_BGR2GRAY);
  } else {
    g = bgr;
  }
  cv::Mat hit(g.size(), CV_8UC1, cv::Scalar(0));
  smeared_rows(g, hit);
  cv::Mat gt = g.t(), hit_t = hit.t();
  smeared_rows(gt, hit_t);
  return static_cast<double>(cv::countNonZero(hit_t)) / static_cast<double>(g.total());
}

double ncc(const cv::Mat& a, const cv::Mat& b, cv::Rect box) {
  box = clip(box, a) & cv::Rect(0, 0, b.cols, b.rows);
  if (box.area() == 0) return 0;
  cv::Mat fa, fb;
  grey(a)(box).convertTo(fa, CV_64F);
  grey(b)(box).convertTo(fb, CV_64F);
  cv::Scalar ma, sa, mb, sb;
  cv::meanStdDev(fa, ma, sa);
  cv::meanStdDev(fb, mb, sb);
  if (sa[0] < kFlatStdDev || sb[0] < kFlatStdDev) return 0;
  return cv::mean((fa - ma[0]).mul(fb - mb[0]))[0] / (sa[0] * sb[0]);
}

Result<std::unique_ptr<NaivePuppet>> NaivePuppet::create(const avatar::Avatar& avatar,
                                                         cv::Size output, render::Framing framing) {
  auto bgr = render::to_bgr8(avatar.image, cv::Scalar(0, 0, 0), avatar.name);
  if (!bgr) return bgr.error();
  std::unique_ptr<NaivePuppet> p(new NaivePuppet());
  const cv::Mat m = render::framing_transform(avatar, output, framing);
  cv::warpAffine(*bgr, p->framed_, m, output, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  const cv::Matx23d a(m.ptr<double>());
  for (int i = 0; i < 68; ++i) {
    const double x = avatar.landmarks(i, 0), y = avatar.landmarks(i, 1);
    p->points_(i, 0) = static_cast<float>(a(0, 0) * x + a(0, 1) * y + a(0, 2));
    p->points_(i, 1) = static_cast<float>(a(1, 0) * x + a(1, 1) * y + a(1, 2));
  }
  auto mesh = render::build_mesh(p->points_, output);
  if (!mesh) return mesh.error();
  p->mesh_ = std::move(*mesh);
  p->warper_.set_mesh(p->mesh_, p->framed_);
  return p;
}

cv::Mat NaivePuppet::render(const track::Shape2D& driver_neutral, const track::Shape2D& driver) {
  const avatar::Landmarks d0 = driver_neutral, dt = driver;
  // T: the driver's pose change; S: driver's neutral -> avatar (output frame).
  const cv::Matx23f t = render::fit_face_similarity(d0, dt);
  const cv::Matx23f s = render::fit_face_similarity(d0, points_);
  cv::Matx23f t_inv, s_inv;
  cv::invertAffineTransform(t, t_inv);
  cv::invertAffineTransform(s, s_inv);
  auto apply = [](const cv::Matx23f& m, float x, float y) {
    return cv::Point2f(m(0, 0) * x + m(0, 1) * y + m(0, 2), m(1, 0) * x + m(1, 1) * y + m(1, 2));
  };
  avatar::Landmarks target;
  for (int i = 0; i < 68; ++i) {
    // Deformation in the driver's neutral frame, carried into the avatar by S's linear part,
    // added to the avatar; then the pose change conjugated into the avatar: S T S^-1.
    const cv::Point2f back = apply(t_inv, dt(i, 0), dt(i, 1));
    const float dx = back.x - d0(i, 0), dy = back.y - d0(i, 1);
    const float ax = points_(i, 0) + s(0, 0) * dx + s(0, 1) * dy;
    const float ay = points_(i, 1) + s(1, 0) * dx + s(1, 1) * dy;
    const cv::Point2f in_driver = apply(s_inv, ax, ay);
    const cv::Point2f moved = apply(t, in_driver.x, in_driver.y);
    const cv::Point2f q = apply(s, moved.x, moved.y);
    target(i, 0) = q.x;
    target(i, 1) = q.y;
  }
  render::mesh_targets(mesh_, target, targets_);
  cv::Mat out(framed_.size(), CV_8UC3);
  warper_.warp(targets_, out);
  return out;
}

Result<Replay> replay(const std::filesystem::path& clip, const pipeline::Settings& settings,
                      const avatar::Avatar* avatar, const pipeline::UserProfile* profile) {
  auto pipe = pipeline::Pipeline::create(settings);
  if (!pipe) return pipe.error();
  if (avatar != nullptr) {
    if (auto r = (*pipe)->use_avatar(*avatar); !r) return r.error();
  }
  if (profile != nullptr) (*pipe)->use_profile(*profile);
  auto source = io::open_source("replay:" + clip.string(), {});
  if (!source) return source.error();
  Replay out;
  for (;;) {
    auto frame = (*source)->read(std::chrono::milliseconds(60'000));
    if (!frame) {
      if (frame.error().code == Errc::kEndOfStream) break;
      return frame.error();
    }
    auto rendered = (*pipe)->process(*frame);
    if (!rendered) return rendered.error();
    out.driver.push_back(frame->pixels().clone());
    out.output.push_back(rendered->pixels().clone());
    const track::FaceState& face = (*pipe)->face();
    out.tracked.push_back(face.ok);
    out.tracker_points.push_back(face.points / (*pipe)->tracking_scale());
    out.shape_points.push_back((*pipe)->shown().target);
  }
  return out;
}

std::vector<Features> features_of_points(const std::vector<cv::Mat>& frames,
                                         const std::vector<track::Shape2D>& points,
                                         const std::vector<bool>& ok) {
  std::vector<Features> f;
  cv::Mat gray;
  for (std::size_t i = 0; i < frames.size() && i < points.size(); ++i) {
    if (i < ok.size() && !ok[i]) {
      f.emplace_back();
      continue;
    }
    cv::cvtColor(frames[i], gray, cv::COLOR_BGR2GRAY);
    f.push_back(features_of(gray, points[i]));
  }
  return f;
}

Reenactment reenactment(const std::vector<cv::Mat>& output, const std::vector<cv::Mat>& driver,
                        const std::vector<Features>& features) {
  Reenactment r;
  double rest_p = 0, rest_s = 0;
  int rest = 0;
  const std::size_t n = std::min({output.size(), driver.size(), features.size()});
  for (std::size_t i = 0; i < n; ++i) {
    if (!features[i].found) continue;
    const double p = psnr(output[i], driver[i], features[i].box);
    const double q = ssim(output[i], driver[i], features[i].box);
    r.frame.push_back(static_cast<int>(i));
    r.psnr_db.push_back(p);
    r.ssim.push_back(q);
    r.mean_psnr_db += p;
    r.mean_ssim += q;
    if (i > 0) rest_p += p, rest_s += q, ++rest;
  }
  if (!r.frame.empty()) {
    r.mean_psnr_db /= static_cast<double>(r.frame.size());
    r.mean_ssim /= static_cast<double>(r.frame.size());
  }
  if (rest > 0) {
    r.mean_psnr_db_after_first = rest_p / rest;
    r.mean_ssim_after_first = rest_s / rest;
  }
  return r;
}

std::vector<Features> measure_all(Landmarker& landmarker, const std::vector<cv::Mat>& frames) {
  std::vector<Features> f;
  f.reserve(frames.size());
  for (const cv::Mat& m : frames) f.push_back(landmarker.measure(m));
  return f;
}

std::vector<cv::Mat> run_naive(NaivePuppet& puppet, const std::vector<Features>& driver) {
  std::vector<cv::Mat> out;
  const Features* neutral = nullptr;
  const Features* last = nullptr;
  for (const Features& d : driver) {
    if (d.found) {
      if (neutral == nullptr) neutral = &d;
      last = &d;
    }
    out.push_back(last ? puppet.render(neutral->points, last->points) : puppet.neutral().clone());
  }
  return out;
}

cv::Rect tight_face_crop(const avatar::Landmarks& p, cv::Size size) {
  const cv::Rect2f box(cv::Point2f(p.col(0).minCoeff(), p.col(1).minCoeff()),
                       cv::Point2f(p.col(0).maxCoeff(), p.col(1).maxCoeff()));
  return cv::Rect(cv::Rect2f(box.x - 0.1f * box.width, box.y - 0.25f * box.height,
                             1.2f * box.width, 1.35f * box.height)) &
         cv::Rect(cv::Point(0, 0), size);
}

cv::Rect face_region(const Features& d, double scale, double margin) {
  const double w = d.box.width * scale, h = d.box.height * scale;
  return cv::Rect(cvRound(d.box.x * scale - margin * w), cvRound(d.box.y * scale - margin * h),
                  cvRound(w * (1 + 2 * margin)), cvRound(h * (1 + 2 * margin)));
}

std::vector<double> privacy_ncc(const std::vector<Features>& driver,
                                const std::vector<cv::Mat>& driver_frames,
                                const std::vector<cv::Mat>& output) {
  std::vector<double> out;
  cv::Mat small;
  const std::size_t n = std::min({driver.size(), driver_frames.size(), output.size()});
  for (std::size_t i = 0; i < n; ++i) {
    if (!driver[i].found) continue;
    const cv::Mat& cam = driver_frames[i];
    cv::resize(output[i], small, cam.size(), 0, 0, cv::INTER_AREA);
    out.push_back(ncc(cam, small, face_region(driver[i], 1.0, kPrivacyMargin)));
  }
  return out;
}

}  // namespace guise::eval
