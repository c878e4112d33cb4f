#include "pipeline/pipeline.hpp"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>
#include <spdlog/spdlog.h>

#include "avatar/load.hpp"
#include "transfer/fap.hpp"
#include "render/gaze.hpp"

namespace guise::pipeline {

namespace {
// Frames alive at once: the output thread's last frame, the hand-over slot, the one being
// rendered, and one for a sink that is still writing.
constexpr std::size_t kOutputPoolSize = 4;
// Eye openness relative to the user's neutral is clamped to this (wide-eyed surprise).
constexpr float kMaxRelativeOpenness = 1.4f;

// The synthesised pupil stays this far (eye-frame units) from the eye's centre: beyond it
// the iris would be clipped away by the lids.
constexpr float kMaxGazeX = 0.35f, kMaxGazeY = 0.2f;

// The tracker's smoothed pupil (eye-corner frame: origin at the outer corner, x towards
// the inner one) in the renderer's eye frame (origin between the corners, x along 36->39
// or 42->45, i.e. towards image right for both eyes).
cv::Point2f render_eye_frame(const track::EyeState& eye, int e) {
  const float x = eye.pupil_rel.x(), y = eye.pupil_rel.y();
  return e == 0 ? cv::Point2f(x - 0.5f, y) : cv::Point2f(0.5f - x, y);
}

// Framing keep shows the avatar's whole picture as it is, like the user's own camera
// view: the head then moves and scales 1:1 with the user's. The cropped framings
// (portrait, letterbox) damp both so the face stays framed.
transfer::TransferOptions transfer_options(const Settings& settings) {
  transfer::TransferOptions o;
  o.alpha = settings.alpha;
  o.residual_weight = settings.residual_weight;
  o.block_mapping = settings.block_mapping;
  if (settings.framing == render::Framing::kKeep) {
    o.translation_gain = 1.f;
    o.scale_gain = 1.f;
  }
  o.translation_gain *= 1.f - std::clamp(settings.pose_damping, 0.f, 1.f);
  return o;
}

// The lids' opening of eye \p e (0: the right eye, 1: the left) across the corner line, per
// corner distance, and the eye's frame.
struct Lids {
  cv::Point2f down;  // unit, perpendicular to the corner line, down the face
  float corner = 0;  // corner distance, pixels
  float opening[2] = {0, 0};  // pairs (b+1, b+5) and (b+2, b+4), pixels along down
};
Lids lids_of(const avatar::Landmarks& p, int e) {
  const int b = landmark::eye(e).first;
  const cv::Point2f c0(p(b, 0), p(b, 1)), c1(p(b + 3, 0), p(b + 3, 1));
  Lids l;
  l.corner = std::hypot(c1.x - c0.x, c1.y - c0.y);
  if (!(l.corner > 1e-3f)) return l;
  const cv::Point2f x = (c1 - c0) * (1.f / l.corner);
  l.down = {-x.y, x.x};
  for (int k = 0; k < 2; ++k) {
    const cv::Point2f up(p(b + 1 + k, 0), p(b + 1 + k, 1)), lo(p(b + 5 - k, 0), p(b + 5 - k, 1));
    l.opening[k] = (lo - up).dot(l.down);
  }
  return l;
}

// Sets the lids' opening of \p target, per corner distance, to the avatar's own (\p neutral)
// times 1 + gain (rel - 1), \p rel being the user's opening relative to their neutral one as
// the camera shows it: both lids move, half each, and never cross.
void set_lids(avatar::Landmarks& target, const avatar::Landmarks& neutral,
              const std::array<float, 2>& rel, float gain) {
  for (int e = 0; e < 2; ++e) {
    const Lids t = lids_of(target, e), n = lids_of(neutral, e);
    if (!(t.corner > 1e-3f) || !(n.corner > 1e-3f) || !std::isfinite(rel[e])) continue;
    const int b = landmark::eye(e).first;
    const float k_open = std::max(0.f, 1.f + gain * (rel[e] - 1.f));
    for (int k = 0; k < 2; ++k) {
      const float want = n.opening[k] / n.corner * k_open * t.corner;
      const float half = 0.5f * (want - t.opening[k]);
      if (!std::isfinite(half)) continue;
      target(b + 1 + k, 0) -= half * t.down.x, target(b + 1 + k, 1) -= half * t.down.y;
      target(b + 5 - k, 0) += half * t.down.x, target(b + 5 - k, 1) += half * t.down.y;
    }
  }
}

template <typename M>
M lerp(const M& a, const M& b, float t) {
  return a + (b - a) * t;
}
}  // namespace

Pipeline::Pipeline(const Settings& settings, track::Tracker tracker, transfer::Transfer transfer,
                   std::unique_ptr<render::AvatarRenderer> renderer)
    : settings_(settings),
      pool_(settings.output.width, settings.output.height, CV_8UC3, kOutputPoolSize),
      yuyv_pool_(settings.output.pixel_format == PixelFormat::kYuyv
                     ? std::make_unique<BufferPool>(settings.output.width, settings.output.height,
                                                    CV_8UC2, kOutputPoolSize)
                     : nullptr),
      tracker_(std::move(tracker)),
      transfer_(std::move(transfer)),
      renderer_(std::move(renderer)) {}

Result<std::unique_ptr<Pipeline>> Pipeline::create(const Settings& settings) {
  if (settings.output.width < 16 || settings.output.height < 16 || settings.output.width % 2 ||
      settings.output.height % 2) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("output size {}x{}: width and height must be even and >= 16",
                                  settings.output.width, settings.output.height));
  }
  track::TrackerOptions tracker_options;
  tracker_options.point_smoothing.face.min_cutoff_hz = settings.smoothing_hz;
  tracker_options.point_smoothing.face.beta = settings.smoothing_beta;
  tracker_options.face_choice.switch_area_ratio = settings.switch_area_ratio;
  tracker_options.face_choice.switch_checks = settings.switch_checks;
  // Every option is checked, then the avatar: a bad one is refused before the models load
  // and the renderer starts.
  if (auto ok = tracker_options.validate(); !ok) return ok.error();
  const transfer::TransferOptions topts = transfer_options(settings);
  if (auto ok = topts.validate(); !ok) return ok.error();
  auto first = avatar::load_avatar(settings.avatar, settings.avatar_dir);
  if (!first) return first.error();
  auto tracker = track::Tracker::create(tracker_options);
  if (!tracker) return tracker.error();
  auto transfer = transfer::Transfer::create({}, topts);
  if (!transfer) return transfer.error();
  render::RenderOptions ropts;
  ropts.output = {settings.output.width, settings.output.height};
  ropts.framing = settings.framing;
  ropts.background = settings.background;
  ropts.background_override = settings.background_override;
  ropts.backend = settings.backend;
  ropts.mouth = settings.mouth;
  ropts.texture_weight = settings.texture_weight;
  // The texture basis is optional: without it the avatar renders as before (a warning).
  const auto texture_path = track::default_model_dir() / "texture_basis.txt";
  if (auto basis = render::load_texture_basis(texture_path)) {
    ropts.texture = std::make_shared<const render::TextureBasis>(std::move(*basis));
  } else if (basis.error().code == Errc::kNotFound) {
    spdlog::warn("{}; rendering without expression wrinkles", basis.error().message);
  } else {
    return basis.error();
  }
  auto renderer = render::AvatarRenderer::create(ropts);
  if (!renderer) return renderer.error();
  std::unique_ptr<Pipeline> p(new Pipeline(settings, std::move(*tracker), std::move(*transfer),
                                           std::move(*renderer)));
  if (auto r = p->use_avatar(std::move(*first)); !r) return r.error();
  return p;
}

Result<avatar::Avatar> Pipeline::load(std::string_view ref) const {
  return avatar::load_avatar(ref, settings_.avatar_dir);
}

Result<void> Pipeline::use_avatar(std::string_view ref) {
  auto loaded = load(ref);
  if (!loaded) return loaded.error();
  return use_avatar(std::move(*loaded));
}

Result<void> Pipeline::use_avatar(avatar::Avatar avatar) {
  auto next = std::make_unique<avatar::Avatar>(std::move(avatar));
  // Both stages must accept the avatar before anything changes.
  transfer::Transfer candidate = transfer_;
  if (auto r = candidate.register_avatar(*next); !r) return r.error();
  if (auto r = renderer_->set_avatar(*next); !r) return r.error();
  transfer_ = std::move(candidate);
  avatar_ = std::move(next);
  const render::RenderInput neutral = renderer_->neutral_input();
  avatar_gaze_ = neutral.pupil_rel;
  if (face_.ok) {
    input_.avatar = neutral.avatar;
    drive_from_face(face_);
  } else {
    input_ = neutral;
  }
  return {};
}

void Pipeline::recalibrate(bool save) {
  capture_.reset();
  neutral_captured_ = false;
  user_neutral_.reset();
  openness_samples_ = 0;
  gaze_samples_ = {0, 0};
  profile_applies_ = false;
  save_capture_ = save;
}

void Pipeline::use_profile(UserProfile profile) {
  user_expressions_.clear();
  for (const auto& x : profile.expressions) user_expressions_.push_back({x.name, x.shape});
  profile_ = std::move(profile);
  recalibrate();
  profile_applies_ = true;
}

void Pipeline::forget_profile() {
  profile_.reset();
  user_expressions_.clear();
  recalibrate();
}

const std::vector<transfer::UserExpression>& Pipeline::active_expressions() const {
  static const std::vector<transfer::UserExpression> kNone;
  return profile_applies_ ? user_expressions_ : kNone;
}

void Pipeline::take_profile_neutral() {
  user_neutral_->shape = profile_->neutral;
  for (int e = 0; e < 2; ++e) {
    neutral_openness_[e] = profile_->eye_openness[e];
    neutral_gaze_[e] = {profile_->gaze[e][0], profile_->gaze[e][1]};
  }
  openness_samples_ = 1;
  gaze_samples_ = {1, 1};
  neutral_captured_ = true;
}

Result<void> Pipeline::start_expression_capture(std::vector<std::string> names,
                                                ExpressionCaptureOptions options) {
  if (names.empty()) {  // the avatar's keyframes, or the six the synthesis knows
    for (const auto& k : avatar_->keyframes) names.push_back(k.name);
    if (names.empty()) names.assign(transfer::kExpressions.begin(), transfer::kExpressions.end());
  }
  auto c = ExpressionCapture::create(std::move(names), options);
  if (!c) return c.error();
  expression_capture_ = std::move(*c);
  return {};
}

void Pipeline::cancel_expression_capture() { expression_capture_.reset(); }

std::vector<CaptureEvent> Pipeline::take_capture_events() {
  std::vector<CaptureEvent> e;
  e.swap(capture_events_);
  return e;
}

void Pipeline::feed_expression_capture() {
  std::array<cv::Point2f, 2> gaze;
  for (int e = 0; e < 2; ++e) {
    gaze[e] = face_.eyes[e].pupil_ok ? render_eye_frame(face_.eyes[e], e) : neutral_gaze_[e];
  }
  expression_capture_->add(face_, gaze, capture_events_);
  if (!expression_capture_->finished()) return;
  if (auto p = expression_capture_->result()) {
    // The new profile is the user's from this frame on (the head's reference pose stays;
    // with none yet, the next face takes the profile's neutral, as at a start).
    const std::optional<transfer::UserNeutral> before = user_neutral_;
    use_profile(*p);
    if (before) {
      user_neutral_ = before;
      take_profile_neutral();
      (void)transfer_.register_user(*user_neutral_, active_expressions());
    }
    captured_profile_ = std::move(*p);
  }
  expression_capture_.reset();
}

std::optional<UserProfile> Pipeline::take_captured_profile() {
  std::optional<UserProfile> p = std::move(captured_profile_);
  captured_profile_.reset();
  return p;
}

void Pipeline::set_mouth(render::MouthMode mode) {
  // The renderer reads its options at creation; keep the setting for the next avatar too.
  settings_.mouth = mode;
}

void Pipeline::set_background(const render::Background& background) {
  settings_.background_override = background;
  renderer_->set_background(background);
}

Result<void> Pipeline::set_smoothing(float min_cutoff_hz, float beta) {
  track::LandmarkSmoothingOptions o = tracker_.options().point_smoothing;
  o.face.min_cutoff_hz = min_cutoff_hz;
  o.face.beta = beta;
  if (auto r = tracker_.set_point_smoothing(o); !r) return r;
  settings_.smoothing_hz = min_cutoff_hz;
  settings_.smoothing_beta = beta;
  return {};
}

Result<void> Pipeline::set_texture_weight(float weight) {
  if (auto r = renderer_->set_texture_weight(weight); !r) return r;
  settings_.texture_weight = weight;
  return {};
}

Result<void> Pipeline::set_transfer(float alpha, float pose_damping) {
  if (!(alpha >= 0.f && alpha <= 1.f) || !(pose_damping >= 0.f && pose_damping <= 1.f)) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("alpha {} and pose damping {} must be within 0..1", alpha, pose_damping));
  }
  Settings next = settings_;
  next.alpha = alpha;
  next.pose_damping = pose_damping;
  auto t = transfer::Transfer::create({}, transfer_options(next));
  if (!t) return t.error();
  if (auto r = t->register_avatar(*avatar_); !r) return r.error();
  if (user_neutral_) {
    if (auto r = t->register_user(*user_neutral_, active_expressions()); !r) return r.error();
  }
  transfer_ = std::move(*t);
  settings_.alpha = alpha;
  settings_.pose_damping = pose_damping;
  return {};
}

void Pipeline::acquire(const cv::Rect& box, const cv::Mat& gray, TimestampNs t) {
  acquire(std::span<const cv::Rect>(&box, 1), gray, t);
}

void Pipeline::acquire(std::span<const cv::Rect> boxes, const cv::Mat& gray, TimestampNs t) {
  if (gray.size() != gray_.size()) return;  // a frame of the camera's previous size
  if (!tracker_.needs_detection()) {
    if (auto switched = tracker_.consider_switch(gray, boxes, t)) face_ = *switched;
    return;
  }
  if (boxes.empty()) return;
  // Not necessarily the first box: a background face is not taken while the user is
  // briefly hidden (track::FaceChoiceOptions).
  face_ = tracker_.acquire_best(gray, boxes, t);
}

Result<RenderedFrame> Pipeline::acquire_frame(TimestampNs timestamp) {
  auto buffer = pool_.acquire();
  if (!buffer) {
    return make_error(Errc::kBusy, "every output frame is in use; the frame is dropped");
  }
  return RenderedFrame(std::move(*buffer), sequence_++, timestamp);
}

void Pipeline::drive_from_face(const track::FaceState& face) {
  // Shape transfer (eq. 12 + head pose) gives avatar-image pixels; frame them.
  input_.target = renderer_->to_output(transfer_.apply(face));
  for (int e = 0; e < 2; ++e) {
    const auto& eye = face.eyes[e];
    // The tracker's smoothed relative pupil: pupil_px is unsmoothed and belongs to the
    // raw landmarks, so measuring it against the smoothed points would add the smoothing
    // lag of the eye corners (head motion) to the gaze.
    if (eye.pupil_ok) {
      const cv::Point2f user = render_eye_frame(eye, e);
      const cv::Point2f rest = gaze_samples_[e] > 0 ? neutral_gaze_[e] : user;
      // On a photo the pupils move further than the camera shows the user's: the pupil
      // reading under-reads an iris' move (the lids clip the iris), the user's and the
      // photo's alike (docs/rendering.md, "Gaze on photos").
      const float gain = renderer_->photo() ? settings_.photo_gaze_gain : 1.f;
      const cv::Point2f g = avatar_gaze_[e] + gain * (user - rest);
      input_.pupil_rel[e] = {std::clamp(g.x, -kMaxGazeX, kMaxGazeX),
                             std::clamp(g.y, -kMaxGazeY, kMaxGazeY)};
    }
    input_.eye_openness[e] =
        std::clamp(eye.openness / std::max(neutral_openness_[e], 1e-3f), 0.f, kMaxRelativeOpenness);
  }
  // On a photo the lids follow the eye openness the camera shows, not the transfer's lids
  // (these, taken through the pose-normalised 3D shape, close as the head turns), and
  // move further than the user's: a photo's eye, warped, shows less of the lids' motion
  // than its points make, as the iris and the lashes stay where they were drawn
  // (docs/rendering.md, "Eyes on photos").
  if (renderer_->photo()) {
    set_lids(input_.target, renderer_->neutral_target(), input_.eye_openness,
             settings_.photo_lid_gain);
  }
  input_.mouth_openness = render::mouth_openness_of(face.points);
}

void Pipeline::ease_to_neutral() {
  const render::RenderInput n = renderer_->neutral_input();
  const float k = settings_.ease_to_neutral;
  input_.target = lerp(input_.target, n.target, k);
  for (int e = 0; e < 2; ++e) {
    input_.pupil_rel[e] = input_.pupil_rel[e] + (n.pupil_rel[e] - input_.pupil_rel[e]) * k;
    input_.eye_openness[e] += (n.eye_openness[e] - input_.eye_openness[e]) * k;
  }
  input_.mouth_openness += (n.mouth_openness - input_.mouth_openness) * k;
}

Result<RenderedFrame> Pipeline::render(const render::OralCavityInput* oral, TimestampNs t) {
  auto out = acquire_frame(t);
  if (!out) return out;
  if (auto r = renderer_->render(input_, oral, *out); !r) return r.error();
  if (yuyv_pool_) {
    // A frame without its YUYV (the pool ran dry) is converted by the sinks.
    if (auto bytes = yuyv_pool_->acquire()) renderer_->attach_yuyv(*out, std::move(*bytes));
  }
  return out;
}

Result<RenderedFrame> Pipeline::process(const CameraFrame& camera) {
  // The tracker's copy: gray, at most tracking_width wide (allocation-free once sized).
  const cv::Mat& bgr = camera.pixels();
  if (bgr.size() != camera_size_) {
    // The camera switched resolution: the last face's coordinates and the re-detection
    // template belong to the old size. Find the face again; the avatar eases meanwhile.
    if (!camera_size_.empty()) tracker_.reset();
    camera_size_ = bgr.size();
  }
  tracking_scale_ = std::min(1.f, static_cast<float>(settings_.tracking_width) /
                                      static_cast<float>(std::max(1, bgr.cols)));
  if (tracking_scale_ < 1.f) {
    cv::cvtColor(bgr, gray_full_, cv::COLOR_BGR2GRAY);
    cv::resize(gray_full_, gray_, cv::Size(), tracking_scale_, tracking_scale_, cv::INTER_AREA);
  } else {
    cv::cvtColor(bgr, gray_, cv::COLOR_BGR2GRAY);
  }
  gray_time_ = camera.timestamp();
  face_ = deferred_detection_ ? tracker_.track(gray_, gray_time_) : tracker_.process(gray_, gray_time_);

  if (tracker_.switches() != switches_seen_) {
    // Another person: ease the avatar over from the pose it shows, and learn the new
    // person's neutral face (the old one's would distort the expressions).
    switches_seen_ = tracker_.switches();
    switch_from_ = input_;
    switch_frames_ = std::max(0, settings_.switch_ease_frames);
    recalibrate();
  }
  if (expression_capture_) feed_expression_capture();
  if (!face_.ok) {
    switch_frames_ = 0;
    ease_to_neutral();
    return render(nullptr, camera.timestamp());
  }
  // The user's neutral: the first confident face at once (so the avatar moves from the
  // first face on), then the calmest frames of the first seconds (NeutralCapture).
  if (!user_neutral_) {
    user_neutral_ = transfer::neutral_from(face_);
    // The profile's neutral: no capture, the avatar follows the user's own rest at once.
    if (profile_ && profile_applies_) take_profile_neutral();
    (void)transfer_.register_user(*user_neutral_, active_expressions());
  }
  if (!neutral_captured_) {
    if (face_.mouth_openness < 0.2f) {
      ++openness_samples_;
      for (int e = 0; e < 2; ++e) {
        neutral_openness_[e] += (face_.eyes[e].openness - neutral_openness_[e]) / openness_samples_;
        if (face_.eyes[e].pupil_ok) {
          ++gaze_samples_[e];
          neutral_gaze_[e] += (render_eye_frame(face_.eyes[e], e) - neutral_gaze_[e]) *
                              (1.f / static_cast<float>(gaze_samples_[e]));
        }
      }
    }
    if (capture_.add(face_)) {
      auto n = capture_.result();
      // Only the neutral SHAPE is refined: the head's reference pose stays the one the
      // avatar has followed since the first face, else the avatar would jump when the
      // capture completes (4 px in a 176x144 self-reenactment, for good).
      if (n && user_neutral_) n->pose = user_neutral_->pose;
      if (n && transfer_.register_user(*n, save_capture_ ? user_expressions_ : active_expressions())) {
        user_neutral_ = *n;
        neutral_captured_ = true;
        if (save_capture_) {
          // `guisectl calibrate`: this neutral is the user's profile from now on.
          UserProfile p = profile_.value_or(UserProfile{});
          p.neutral = n->shape;
          p.eye_openness = neutral_openness_;
          for (int e = 0; e < 2; ++e) p.gaze[e] = {neutral_gaze_[e].x, neutral_gaze_[e].y};
          p.captured = utc_now();
          profile_ = p;
          profile_applies_ = true;
          captured_profile_ = std::move(p);
          save_capture_ = false;
        }
      }
    }
  }
  drive_from_face(face_);
  if (switch_frames_ > 0) {
    const float k = 1.f - static_cast<float>(switch_frames_) /
                              static_cast<float>(settings_.switch_ease_frames + 1);
    input_.target = lerp(switch_from_.target, input_.target, k);
    input_.mouth_openness += (switch_from_.mouth_openness - input_.mouth_openness) * (1.f - k);
    --switch_frames_;
  }
  user_points_ = face_.points / tracking_scale_;
  render::OralCavityInput oral{&camera, user_points_, face_.confidence};
  return render(settings_.mouth == render::MouthMode::kUser ? &oral : nullptr, camera.timestamp());
}

Result<RenderedFrame> Pipeline::neutral() {
  input_ = renderer_->neutral_input();
  return render(nullptr, monotonic_now_ns());
}

Result<RenderedFrame> Pipeline::rerender() { return render(nullptr, monotonic_now_ns()); }

}  // namespace guise::pipeline
