#include "track/tracker.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>

#include <opencv2/imgproc.hpp>

#include "core/option_check.hpp"
#include "track/pupils.hpp"

namespace guise::track {

namespace {
constexpr float kMotionDecay = 0.7f;      // per frame, of the recent-motion estimate
constexpr float kConfidenceScale = 0.15f;  // SVM margin that moves confidence 0.5 -> 0.73
constexpr int kThumbW = 32, kThumbH = 24;    // scene-cut thumbnail
constexpr int kThumbShift = 4;               // its search radius, thumbnail pixels

}  // namespace

const char* to_string(TrackSource s) {
  switch (s) {
    case TrackSource::kNone: return "none";
    case TrackSource::kDetected: return "detected";
    case TrackSource::kTracked: return "tracked";
  }
  return "none";
}

std::filesystem::path default_model_dir() {
  if (const char* e = std::getenv("GUISE_MODEL_DIR"); e && *e) return e;
  std::error_code ec;
  // PREFIX/bin/guised finds PREFIX/share/guise/models, wherever the tree was installed
  // (the Debian package puts a build configured for /usr/local under /usr).
  const auto exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (!ec && exe.parent_path().filename() == "bin") {
    const auto beside = exe.parent_path().parent_path() / "share/guise/models";
    if (std::filesystem::is_regular_file(beside / "shape_model.txt", ec)) return beside;
  }
  const std::filesystem::path installed = GUISE_INSTALLED_MODEL_DIR;
  if (std::filesystem::is_regular_file(installed / "shape_model.txt", ec)) return installed;
  return GUISE_SOURCE_MODEL_DIR;
}

Tracker::Tracker(TrackerOptions options, std::shared_ptr<const Aligner> aligner, ShapeModel shape,
                 FailureModel failure)
    : options_(std::move(options)),
      aligner_(std::move(aligner)),
      shape_model_(std::move(shape)),
      failure_model_(std::move(failure)),
      detector_(options_.detector),
      reinit_(options_.reinit),
      point_filter_(options_.point_smoothing),
      gaze_filter_(options_.gaze_smoothing) {}

Result<Tracker> Tracker::create(const TrackerOptions& options) {
  if (auto ok = options.validate(); !ok) return ok.error();
  auto aligner = Aligner::load(options.predictor_path);
  if (!aligner) return aligner.error();
  const auto dir = options.model_dir.empty() ? default_model_dir() : options.model_dir;
  auto shape = load_shape_model(dir / "shape_model.txt");
  if (!shape) return shape.error();
  auto failure = load_failure_model(dir / "failure_svm.txt");
  if (!failure) return failure.error();
  return Tracker(options, std::move(aligner.value()), std::move(shape.value()),
                 std::move(failure.value()));
}

void Tracker::reset() {
  tracking_ = false;
  have_last_ = false;
  have_fit_ = false;
  reinit_.reset();
  point_filter_.reset();
  gaze_filter_.reset();
  motion_px_ = 0.f;
  lost_.reset();
  switch_seen_ = 0;
}

bool Tracker::scene_cut(const cv::Mat& gray) {
  // The thumbnail: every 5th pixel of a 640x480 frame (nearest), then 4x4 block means.
  // An area resize of the whole frame would cost ~0.1 ms, 6% of the step.
  std::swap(thumb_, last_thumb_);
  cv::resize(gray, thumb_sample_, cv::Size(4 * kThumbW, 4 * kThumbH), 0, 0, cv::INTER_NEAREST);
  cv::resize(thumb_sample_, thumb_, cv::Size(kThumbW, kThumbH), 0, 0, cv::INTER_AREA);
  thumb_ncc_ = 1.f;
  if (last_thumb_.size() != thumb_.size() || options_.scene_cut_ncc <= 0.f) return false;
  // Two flat frames (a lens cap, a black screen) are the same scene; one flat and one not
  // is a change.
  constexpr int n = kThumbW * kThumbH;
  const std::uint8_t* a = thumb_.ptr<std::uint8_t>();
  const std::uint8_t* b = last_thumb_.ptr<std::uint8_t>();
  std::int64_t sa = 0, sb = 0, saa = 0, sbb = 0, sab = 0;
  for (int i = 0; i < n; ++i) {
    const int x = a[i], y = b[i];
    sa += x, sb += y, saa += x * x, sbb += y * y, sab += x * y;
  }
  const double va = static_cast<double>(saa) - static_cast<double>(sa) * sa / n;
  const double vb = static_cast<double>(sbb) - static_cast<double>(sb) * sb / n;
  const double cab = static_cast<double>(sab) - static_cast<double>(sa) * sb / n;
  constexpr double kFlat = n * 4.0;  // grey-level variance 4
  if (va < kFlat && vb < kFlat) return false;
  if (va < kFlat || vb < kFlat) {
    thumb_ncc_ = 0.f;
    return thumb_ncc_ < options_.scene_cut_ncc;
  }
  thumb_ncc_ = static_cast<float>(cab / std::sqrt(va * vb));
  if (thumb_ncc_ >= options_.scene_cut_ncc) return false;
  // Low as it stands: the last thumbnail's centre, searched +-kThumbShift thumbnail
  // pixels in this one, so the whole image shifting (a camera knocked, 80 px at
  // 640x480) is not a new scene. Only here, ~20 us more.
  const cv::Mat centre = last_thumb_(cv::Rect(kThumbShift, kThumbShift, kThumbW - 2 * kThumbShift,
                                              kThumbH - 2 * kThumbShift));
  cv::matchTemplate(thumb_, centre, thumb_match_, cv::TM_CCOEFF_NORMED);
  double best = 0.0;
  cv::minMaxLoc(thumb_match_, nullptr, &best);
  if (std::isfinite(best)) thumb_ncc_ = std::max(thumb_ncc_, static_cast<float>(best));
  return thumb_ncc_ < options_.scene_cut_ncc;
}

void Tracker::lose(TimestampNs t) {
  // Remember the user as last seen confidently; a failed re-acquisition keeps the
  // memory (and the time) of the first loss.
  if (tracking_ && have_last_) {
    LostFace f;
    f.box = box_from_shape(last_raw_);
    reinit_.appearance().copyTo(f.appearance);
    f.lost_ns = t;
    lost_ = std::move(f);
  }
  tracking_ = false;
  reinit_.reset();
}

std::optional<cv::Rect2f> Tracker::last_box() const {
  if (!have_last_) return std::nullopt;
  return box_from_shape(last_raw_);
}

std::optional<cv::Rect2f> Tracker::valid_input(const cv::Mat& gray, FaceState& out) {
  if (gray.empty()) {
    out.reason = "empty-frame";
  } else if (gray.type() != CV_8UC1) {
    out.reason = "not-gray8";
  } else if (gray.cols < 32 || gray.rows < 32) {
    out.reason = "frame-too-small";
  } else {
    return cv::Rect2f(0.f, 0.f, static_cast<float>(gray.cols), static_cast<float>(gray.rows));
  }
  return std::nullopt;
}

FaceState Tracker::fail(const char* reason, TimestampNs t) {
  FaceState s;
  s.ok = false;
  s.reason = reason;
  s.timestamp_ns = t;
  return s;
}

FaceState Tracker::track(const cv::Mat& gray, TimestampNs t) {
  FaceState bad;
  if (!valid_input(gray, bad)) {
    bad.timestamp_ns = t;
    return bad;
  }
  const bool cut = scene_cut(gray);
  if (!tracking_ || !reinit_.has_template()) return fail("no-face", t);
  const ReinitResult r = reinit_.search(gray, motion_px_);
  if (cut && (!r.found || r.score < options_.scene_cut_keep_ncc)) {
    // Another scene (a cut, the camera switched) and the face is not plainly where it
    // was: the last face says nothing about where the user is now, so no hold either.
    // (Something large passing by changes the image too, but the face still matches.)
    ++scene_cuts_;
    lose(t);
    lost_.reset();
    return fail("scene-cut", t);
  }
  if (!r.found || r.score < options_.min_ncc) {
    lose(t);
    return fail("lost", t);
  }
  Shape2D seed = last_raw_;
  seed.col(0).array() += r.shift.x;
  seed.col(1).array() += r.shift.y;
  const cv::Rect2f box = box_from_shape(seed);
  Shape2D fit = aligner_->fit(gray, box);
  const cv::Rect2f refined = box_from_shape(fit);
  const float moved = std::hypot(refined.x - box.x, refined.y - box.y) +
                      std::abs(refined.width - box.width);
  if (moved > options_.second_pass_shift * box.width) {
    fit = aligner_->fit(gray, refined);
    ++second_passes_;
  }
  return finish(gray, fit, TrackSource::kTracked, t, r.score);
}

FaceState Tracker::acquire(const cv::Mat& gray, const cv::Rect& box, TimestampNs t) {
  FaceState bad;
  if (!valid_input(gray, bad)) {
    bad.timestamp_ns = t;
    return bad;
  }
  // The detector box seeds the first pass; the box refined from that shape (in detector
  // convention) seeds the second, which fixes loose or offset detector boxes.
  Shape2D fit = aligner_->fit(gray, cv::Rect2f(box), true);
  fit = aligner_->fit(gray, box_from_shape(fit), true);
  point_filter_.reset();
  gaze_filter_.reset();
  have_fit_ = false;
  motion_px_ = 0.f;
  last_check_ns_ = t;  // the first switch check comes an interval after acquisition
  switch_seen_ = 0;
  return finish(gray, fit, TrackSource::kDetected, t, 1.f);
}

bool Tracker::wants_switch_check(TimestampNs t) const {
  if (!tracking_ || options_.face_choice.switch_checks <= 0) return false;
  const double interval_ns = 1e9 * static_cast<double>(options_.face_choice.switch_interval_s);
  return t < last_check_ns_ || static_cast<double>(t - last_check_ns_) >= interval_ns;
}

std::optional<FaceState> Tracker::consider_switch(const cv::Mat& gray,
                                                  std::span<const cv::Rect> boxes, TimestampNs t) {
  last_check_ns_ = t;
  if (!tracking_ || !have_last_ || gray.empty() || gray.type() != CV_8UC1) {
    switch_seen_ = 0;
    return std::nullopt;
  }
  const FaceChoiceOptions& o = options_.face_choice;
  const cv::Rect2f now = box_from_shape(last_raw_);
  // The largest face that is not the tracked one and clearly larger than it.
  const cv::Rect* best = nullptr;
  for (const cv::Rect& b : boxes) {
    const cv::Rect2f bf(b);
    const float inter = (bf & now).area();
    const float iou = inter / (bf.area() + now.area() - inter);
    if (iou >= 0.3f || bf.area() < o.switch_area_ratio * now.area()) continue;
    if (best == nullptr || b.area() > best->area()) best = &b;
  }
  if (best == nullptr) {
    switch_seen_ = 0;
    return std::nullopt;
  }
  // The same face as on the last check: its centre within a box side of the last one.
  const cv::Rect2f bf(*best);
  const cv::Point2f c(bf.x + bf.width / 2.f, bf.y + bf.height / 2.f);
  const cv::Point2f l(switch_box_.x + switch_box_.width / 2.f,
                      switch_box_.y + switch_box_.height / 2.f);
  const bool same = switch_seen_ > 0 && std::hypot(c.x - l.x, c.y - l.y) < switch_box_.width;
  switch_seen_ = same ? switch_seen_ + 1 : 1;
  switch_box_ = bf;
  if (switch_seen_ < o.switch_checks) return std::nullopt;
  switch_seen_ = 0;
  ++switches_;
  lost_.reset();
  FaceState s = acquire(gray, *best, t);
  return s;
}

FaceState Tracker::process(const cv::Mat& gray, TimestampNs t) {
  FaceState s = track(gray, t);
  if (s.ok && wants_switch_check(t)) {
    const std::vector<cv::Rect> boxes = detector_.detect(gray);
    if (auto switched = consider_switch(gray, boxes, t)) return *switched;
    return s;
  }
  if (s.ok || !needs_detection()) return s;
  FaceState bad;
  if (!valid_input(gray, bad)) {
    bad.timestamp_ns = t;
    return bad;
  }
  const std::vector<cv::Rect> boxes = detector_.detect(gray);
  if (boxes.empty()) {
    if (s.reason == "no-face") return s;
    s.reason = s.reason + "+no-face";
    return s;
  }
  FaceState a = acquire_best(gray, boxes, t);
  if (!a.ok && a.reason == "other-face" && s.reason != "no-face") a.reason = s.reason + "+other-face";
  return a;
}

FaceState Tracker::acquire_best(const cv::Mat& gray, std::span<const cv::Rect> boxes,
                                TimestampNs t) {
  FaceState bad;
  if (!valid_input(gray, bad)) {
    bad.timestamp_ns = t;
    return bad;
  }
  const LostFace* lost = lost_face();
  // While the user was lost only briefly, only a face that could be the user is taken.
  const bool holding =
      lost != nullptr && t >= lost->lost_ns &&
      static_cast<double>(t - lost->lost_ns) < 1e9 * static_cast<double>(options_.face_choice.hold_s);
  const std::vector<FaceCandidate> c = score_faces(gray, boxes, lost, options_.face_choice);
  for (const FaceCandidate& f : c) {
    if (!holding || f.plausible) return acquire(gray, f.box, t);
  }
  return fail(c.empty() ? "no-face" : "other-face", t);
}

FaceState Tracker::finish(const cv::Mat& gray, const Shape2D& raw, TrackSource source,
                          TimestampNs t, float ncc) {
  FaceState s;
  s.timestamp_ns = t;
  s.source = source;
  const float iod = eye_distance(raw);
  int outside = 0;
  for (int i = 0; i < kNumPoints; ++i) {
    outside += raw(i, 0) < 0.f || raw(i, 1) < 0.f || raw(i, 0) > gray.cols - 1.f ||
               raw(i, 1) > gray.rows - 1.f;
  }
  const char* reason = nullptr;
  float margin = 1.f;
  if (!raw.allFinite()) {
    reason = "fit-diverged";
  } else if (iod < options_.min_eye_distance_px) {
    reason = "face-too-small";
  } else if (outside > options_.max_outside_fraction * kNumPoints) {
    reason = "face-cut-by-border";
  } else if (source == TrackSource::kTracked && have_last_ &&
             std::abs(std::log(iod / eye_distance(last_raw_))) > std::log(options_.max_scale_jump)) {
    // Faces do not change size by a quarter between frames; fits that collapse onto an
    // occluder or a background patch do.
    reason = "scale-jump";
  } else if (options_.failure_check) {
    if (!failure_features(gray, raw, failure_model_.reference, feature_, scratch_)) {
      reason = "flat-face-region";
    } else {
      margin = failure_model_.decision(feature_) - failure_model_.threshold;
      if (margin < 0.f) reason = "failure-check";
    }
  }
  s.confidence = 1.f / (1.f + std::exp(-margin / kConfidenceScale));
  if (reason != nullptr) {
    if (std::strcmp(reason, "failure-check") != 0) s.confidence = 0.f;  // not scored
    s.ok = false;
    s.reason = reason;
    s.points = raw;
    lose(t);
    return s;
  }
  (void)ncc;

  // Motion: decaying maximum of the per-frame centroid displacement.
  if (have_last_ && source == TrackSource::kTracked) {
    const float d = (raw.colwise().mean() - last_raw_.colwise().mean()).norm();
    motion_px_ = std::max(d, motion_px_ * kMotionDecay);
  }
  last_raw_ = raw;
  have_last_ = true;
  tracking_ = true;
  lost_.reset();
  reinit_.update(gray, box_from_shape(raw));

  float dt = options_.frame_interval_s;
  if (have_t_ && t > last_t_) dt = static_cast<float>(static_cast<double>(t - last_t_) * 1e-9);
  last_t_ = t;
  have_t_ = true;

  Shape2D pts = raw;
  if (options_.smoothing) {
    pts = point_filter_.filter(raw, dt, iod);
  }
  s.points = pts;
  const ShapeFit fit = fit_shape_model(shape_model_, pts, options_.shape_fit,
                                       have_fit_ ? &last_fit_ : nullptr);
  last_fit_ = fit;
  have_fit_ = true;
  s.pose = fit.pose;
  s.shape = fit.gamma;
  s.shape3d = fit.shape3d;

  // Pupils from the raw fit (it matches this image), expressed in the smoothed frame.
  for (int e = 0; e < 2; ++e) s.eyes[e] = estimate_eye(gray, raw, e);
  if (options_.smoothing) {
    Eigen::Vector4f g(s.eyes[0].pupil_rel.x(), s.eyes[0].pupil_rel.y(), s.eyes[1].pupil_rel.x(),
                      s.eyes[1].pupil_rel.y());
    g = gaze_filter_.filter(g, dt, 1.f);
    s.eyes[0].pupil_rel = g.head<2>();
    s.eyes[1].pupil_rel = g.tail<2>();
  }
  for (int e = 0; e < 2; ++e) {
    const EyeState lid = estimate_eye(cv::Mat(), pts, e);  // openness from smoothed lids
    s.eyes[e].openness = lid.openness;
  }
  s.mouth_openness = mouth_openness(pts);
  s.ok = true;
  return s;
}

Result<void> TrackerOptions::validate() const {
  return OptionCheck("tracker options")
      .nested(detector.validate())
      .nested(face_choice.validate())
      .nested(reinit.validate())
      .nested(shape_fit.validate())
      .nested(point_smoothing.validate())
      .nested(gaze_smoothing.validate("gaze smoothing options"))
      .in_range("min_ncc", min_ncc, -1, 1)
      .above("min_eye_distance_px", min_eye_distance_px, 0)
      .in_range("max_outside_fraction", max_outside_fraction, 0, 1)
      .at_least("max_scale_jump", max_scale_jump, 1)
      .at_least("second_pass_shift", second_pass_shift, 0)
      .above_up_to("frame_interval_s", frame_interval_s, 0, 10)
      .in_range("scene_cut_ncc", scene_cut_ncc, 0, 1)
      .in_range("scene_cut_keep_ncc", scene_cut_keep_ncc, -1, 1)
      .result();
}

}  // namespace guise::track
