#include "pipeline/expression_capture.hpp"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "core/expressions.hpp"
#include "core/landmarks.hpp"
#include "core/option_check.hpp"
#include "transfer/transfer.hpp"

namespace guise::pipeline {

namespace {

constexpr double kNsPerS = 1e9;

// The median of \p v (the upper one of an even count), reordering \p v.
float median_of(std::vector<float>& v) {
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

// The mean move of the brows and the mouth between two shapes, in \p unit.
float expression_change(const track::Shape3D& a, const track::Shape3D& b, float unit) {
  float sum = 0;
  int n = 0;
  for (PointRange r : {landmark::kBrows, landmark::kMouth}) {
    for (int i = r.first; i < r.end(); ++i, ++n) sum += (a.row(i) - b.row(i)).head<2>().norm();
  }
  return sum / static_cast<float>(n) / std::max(unit, 1e-6f);
}

}  // namespace

Result<void> ExpressionCaptureOptions::validate() const {
  return OptionCheck("expression capture options")
      .in_range("prepare_s", prepare_s, 0, 30)
      .above_up_to("hold_s", hold_s, 0, 30)
      .in_range("min_frames", min_frames, 1, 1000)
      .above_up_to("max_turn_deg", max_turn_deg, 0, 90)
      .in_range("min_change", min_change, 0, 1)
      .in_range("max_attempts", max_attempts, 1, 100)
      .result();
}

const char* to_string(CaptureEvent::Kind kind) {
  switch (kind) {
    case CaptureEvent::Kind::kPrepare: return "prepare";
    case CaptureEvent::Kind::kHold: return "hold";
    case CaptureEvent::Kind::kAccepted: return "accepted";
    case CaptureEvent::Kind::kRefused: return "refused";
    case CaptureEvent::Kind::kDone: return "done";
    case CaptureEvent::Kind::kFailed: return "failed";
  }
  return "?";
}

std::string ExpressionCapture::prompt(const std::string& step) {
  if (step == "neutral") return "look at the camera with a relaxed, neutral face";
  if (step == "joy") return "smile broadly, with your eyes too";
  if (step == "surprise") return "look surprised: brows up, mouth open";
  if (step == "anger") return "look angry: brows down and together, lips pressed";
  if (step == "sadness") return "look sad: inner brows up, mouth corners down";
  if (step == "fear") return "look afraid: brows up and together, mouth stretched";
  if (step == "disgust") return "look disgusted: nose wrinkled, upper lip raised";
  return fmt::format("show your '{}' expression", step);
}

Result<ExpressionCapture> ExpressionCapture::create(std::vector<std::string> expressions,
                                                    ExpressionCaptureOptions options) {
  if (auto ok = options.validate(); !ok) return ok.error();
  if (expressions.empty()) {
    return make_error(Errc::kInvalidArgument,
                      "calibrate --expressions: name at least one expression (e.g. joy surprise)");
  }
  std::vector<std::string> steps{"neutral"};
  for (auto& e : expressions) {
    if (!valid_keyframe_name(e) || e == "neutral") {
      return make_error(Errc::kInvalidArgument,
                        fmt::format("calibrate --expressions: '{}' is not an expression name "
                                    "(like the avatar's keyframes, {}; the neutral face is "
                                    "always captured first)", e, kKeyframeNameRule));
    }
    if (std::find(steps.begin(), steps.end(), e) != steps.end()) {
      return make_error(Errc::kInvalidArgument,
                        fmt::format("calibrate --expressions: '{}' is named twice", e));
    }
    steps.push_back(std::move(e));
  }
  return ExpressionCapture(std::move(steps), options);
}

ExpressionCapture::ExpressionCapture(std::vector<std::string> steps, ExpressionCaptureOptions options)
    : options_(options), steps_(std::move(steps)) {
  samples_.reserve(256);
}

CaptureEvent ExpressionCapture::event(CaptureEvent::Kind kind, std::string message) const {
  CaptureEvent e;
  e.kind = kind;
  e.step = step_ < steps_.size() ? steps_[step_] : "";
  e.index = static_cast<int>(step_);
  e.steps = static_cast<int>(steps_.size());
  e.attempt = attempt_;
  e.message = std::move(message);
  return e;
}

void ExpressionCapture::start_step(std::int64_t t, std::vector<CaptureEvent>& events) {
  state_ = State::kPrepare;
  phase_start_ = t;
  last_count_ = static_cast<int>(std::ceil(options_.prepare_s));
  samples_.clear();
  lost_ = turned_ = 0;
  worst_turn_ = 0;
  CaptureEvent e = event(CaptureEvent::Kind::kPrepare, prompt(steps_[step_]));
  e.seconds_left = last_count_;
  events.push_back(std::move(e));
}

void ExpressionCapture::add(const track::FaceState& face, const std::array<cv::Point2f, 2>& gaze,
                            std::vector<CaptureEvent>& events) {
  if (finished()) return;
  const std::int64_t t = face.timestamp_ns;
  if (state_ == State::kIdle) start_step(t, events);
  const double since = static_cast<double>(t - phase_start_) / kNsPerS;
  if (state_ == State::kPrepare) {
    if (since < options_.prepare_s) {
      const int left = static_cast<int>(std::ceil(options_.prepare_s - since));
      if (left < last_count_) {
        last_count_ = left;
        CaptureEvent e = event(CaptureEvent::Kind::kPrepare, prompt(steps_[step_]));
        e.seconds_left = left;
        events.push_back(std::move(e));
      }
      return;
    }
    state_ = State::kHold;
    phase_start_ = t;
    last_count_ = static_cast<int>(std::ceil(options_.hold_s));
    CaptureEvent e = event(CaptureEvent::Kind::kHold, "hold it");
    e.seconds_left = last_count_;
    events.push_back(std::move(e));
  }
  // Holding: this frame counts when it is usable.
  const double held = static_cast<double>(t - phase_start_) / kNsPerS;
  if (held >= options_.hold_s) {
    end_hold(t, events);
    return;
  }
  if (const int left = static_cast<int>(std::ceil(options_.hold_s - held)); left < last_count_) {
    last_count_ = left;
    CaptureEvent e = event(CaptureEvent::Kind::kHold, "hold it");
    e.seconds_left = left;
    events.push_back(std::move(e));
  }
  if (!face.ok) {
    ++lost_;
    return;
  }
  // Turned: yaw from facing the camera; tilted: pitch from the neutral's (a camera above or
  // below the screen sees every face pitched, and the neutral step sets that baseline).
  const float turn = step_ == 0 ? std::abs(face.pose.yaw_deg)
                                : std::max(std::abs(face.pose.yaw_deg),
                                           std::abs(face.pose.pitch_deg - neutral_pitch_));
  if (turn > options_.max_turn_deg) {
    ++turned_;
    worst_turn_ = std::max(worst_turn_, turn);
    return;
  }
  samples_.push_back({transfer::neutral_from(face).shape,
                      {face.eyes[0].openness, face.eyes[1].openness}, gaze, face.pose.pitch_deg});
}

track::Shape3D ExpressionCapture::median(const std::vector<Sample>& samples) {
  track::Shape3D m;
  std::vector<float> v(samples.size());
  for (int i = 0; i < m.rows(); ++i) {
    for (int k = 0; k < 3; ++k) {
      for (std::size_t s = 0; s < samples.size(); ++s) v[s] = samples[s].shape(i, k);
      m(i, k) = median_of(v);
    }
  }
  return m;
}

void ExpressionCapture::end_hold(std::int64_t t, std::vector<CaptureEvent>& events) {
  const std::string& name = steps_[step_];
  std::string refused;
  track::Shape3D shape = track::Shape3D::Zero();
  if (static_cast<int>(samples_.size()) < options_.min_frames) {
    refused = turned_ >= lost_
                  ? fmt::format("the head was turned {:.0f}° (more than {:.0f}°): face the camera",
                                worst_turn_, options_.max_turn_deg)
                  : std::string("the face was lost: stay in view of the camera, in good light");
  } else {
    shape = median(samples_);
    if (step_ > 0) {
      const float change = expression_change(shape, profile_.neutral, eye_distance(profile_.neutral));
      if (change < options_.min_change) {
        refused = fmt::format("too little change from the neutral face ({:.1f}% of the eye "
                              "distance, {:.1f}% needed): make the expression bigger",
                              100 * change, 100 * options_.min_change);
      }
    }
  }
  if (!refused.empty()) {
    events.push_back(event(CaptureEvent::Kind::kRefused, refused));
    if (attempt_ >= options_.max_attempts) {
      state_ = State::kFailed;
      events.push_back(event(CaptureEvent::Kind::kFailed,
                             fmt::format("'{}' was refused {} times ({}); nothing was saved",
                                         name, attempt_, refused)));
      return;
    }
    ++attempt_;
    start_step(t, events);
    return;
  }
  if (step_ == 0) {
    profile_.neutral = shape;
    profile_.captured = utc_now();
    std::vector<float> pitch;
    for (const Sample& s : samples_) pitch.push_back(s.pitch_deg);
    neutral_pitch_ = median_of(pitch);
    for (int e = 0; e < 2; ++e) {
      std::vector<float> o, gx, gy;
      for (const Sample& s : samples_) {
        o.push_back(s.openness[e]);
        gx.push_back(s.gaze[e].x);
        gy.push_back(s.gaze[e].y);
      }
      profile_.eye_openness[e] = std::clamp(median_of(o), 0.01f, 2.f);
      profile_.gaze[e] = {std::clamp(median_of(gx), -2.f, 2.f), std::clamp(median_of(gy), -2.f, 2.f)};
    }
  } else {
    profile_.expressions.push_back({name, shape, utc_now()});
  }
  events.push_back(event(CaptureEvent::Kind::kAccepted,
                         fmt::format("{} frames", samples_.size())));
  ++step_;
  attempt_ = 1;
  if (step_ == steps_.size()) {
    state_ = State::kDone;
    --step_;
    events.push_back(event(CaptureEvent::Kind::kDone, "captured"));
    ++step_;
    return;
  }
  start_step(t, events);
}

std::optional<UserProfile> ExpressionCapture::result() const {
  if (!succeeded()) return std::nullopt;
  return profile_;
}

}  // namespace guise::pipeline
