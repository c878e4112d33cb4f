#pragma once
// The guided capture of `guisectl calibrate --expressions`: the user's neutral face, then
// each named expression, each held for about two seconds after a prompt and a countdown;
// the result is a user profile (docs/profile.md).

#include <array>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core/types.hpp>

#include "core/result.hpp"
#include "pipeline/profile.hpp"
#include "track/face_state.hpp"

namespace guise::pipeline {

/// \brief Timing and acceptance rules of the capture.
struct ExpressionCaptureOptions {
  double prepare_s = 1.5;    ///< the prompt and its countdown, before each hold
  double hold_s = 2.0;       ///< the frames of this long are the capture
  int min_frames = 10;       ///< usable frames a hold needs
  /// A head turned (yaw) more than this is refused, and in an expression's hold one tilted
  /// (pitch) more than this from the neutral's pitch.
  float max_turn_deg = 15.f;
  /// An expression must move the brows and mouth from the neutral by at least this mean
  /// distance, in eye distances (the eye corners' distance of the neutral shape).
  float min_change = 0.015f;
  int max_attempts = 3;      ///< a step refused this many times ends the capture
  /// \brief What is wrong with these options (the first problem found), or nothing.
  Result<void> validate() const;
};

/// \brief What the capture tells its user: each phase of each step, as it starts, and once
/// a second of the countdown.
struct CaptureEvent {
  enum class Kind { kPrepare, kHold, kAccepted, kRefused, kDone, kFailed };
  Kind kind = Kind::kPrepare;
  std::string step;          ///< "neutral" or the expression's name
  int index = 0;             ///< the step's place, 0 = neutral
  int steps = 0;             ///< how many steps in all
  int attempt = 1;
  int seconds_left = 0;      ///< kPrepare, kHold: the countdown (each second once)
  std::string message;       ///< the prompt, or why a step was refused / the capture failed
};
const char* to_string(CaptureEvent::Kind kind);

/// \brief Steps through neutral and then \p expressions, on the times of the frames it is
/// fed (so a recording runs it as a camera does). Each hold's capture is the
/// per-coordinate median of its usable frames' pose-normalised shapes (tracked, head turned
/// and, after the neutral, tilted from the neutral's pitch by at most max_turn_deg). A hold is refused, and its step started again, when it had too few
/// usable frames (the face was lost, the head turned) or, for an expression, when it moved
/// the brows and mouth too little from the neutral just captured. Not thread-safe.
class ExpressionCapture {
 public:
  /// \brief Refuses unknown option values, no expressions, names that are not keyframe
  /// names (letters, digits, '-', '_'), "neutral" and repeats.
  static Result<ExpressionCapture> create(std::vector<std::string> expressions,
                                          ExpressionCaptureOptions options = {});

  /// \brief Feeds one tracked frame (its time is \p face.timestamp_ns); \p gaze: each eye's
  /// pupil in the renderer's eye frame (the neutral's resting gaze). Appends what happened
  /// to \p events.
  void add(const track::FaceState& face, const std::array<cv::Point2f, 2>& gaze,
           std::vector<CaptureEvent>& events);
  bool finished() const { return state_ == State::kDone || state_ == State::kFailed; }
  bool succeeded() const { return state_ == State::kDone; }
  /// \brief The profile once succeeded(): the neutral and every expression, dated now.
  std::optional<UserProfile> result() const;
  /// \brief The prompt of a step (what to do).
  static std::string prompt(const std::string& step);

 private:
  enum class State { kIdle, kPrepare, kHold, kDone, kFailed };
  struct Sample {
    track::Shape3D shape;
    std::array<float, 2> openness;
    std::array<cv::Point2f, 2> gaze;
    float pitch_deg;
  };
  ExpressionCapture(std::vector<std::string> steps, ExpressionCaptureOptions options);
  CaptureEvent event(CaptureEvent::Kind kind, std::string message = {}) const;
  void start_step(std::int64_t t, std::vector<CaptureEvent>& events);
  void end_hold(std::int64_t t, std::vector<CaptureEvent>& events);
  static track::Shape3D median(const std::vector<Sample>& samples);

  ExpressionCaptureOptions options_;
  std::vector<std::string> steps_;  ///< "neutral", then the expressions
  State state_ = State::kIdle;
  std::size_t step_ = 0;
  int attempt_ = 1;
  std::int64_t phase_start_ = 0;
  int last_count_ = 0;
  std::vector<Sample> samples_;
  int lost_ = 0, turned_ = 0;
  float worst_turn_ = 0;
  float neutral_pitch_ = 0;
  UserProfile profile_;
};

}  // namespace guise::pipeline
