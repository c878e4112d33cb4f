#pragma once

#include <filesystem>
#include <memory>
#include <optional>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

#include "core/frame.hpp"
#include "core/result.hpp"
#include "track/aligner.hpp"
#include "track/detector.hpp"
#include "track/face_state.hpp"
#include "track/face_choice.hpp"
#include "track/failure_detector.hpp"
#include "track/landmark_smoother.hpp"
#include "track/one_euro.hpp"
#include "track/reinit.hpp"
#include "track/shape_model.hpp"

namespace guise::track {

/// \brief Where the tracker's models live: $GUISE_MODEL_DIR if set, else PREFIX/share/guise/
/// models beside the running PREFIX/bin program, else the configured data dir, else the
/// source tree's models/ (development builds).
std::filesystem::path default_model_dir();

/// \brief Tracker options; the defaults are the tuned ones (docs/tracking.md).
struct TrackerOptions {
  std::filesystem::path predictor_path = kDefaultPredictorPath;
  std::filesystem::path model_dir;  ///< empty: default_model_dir()
  DetectorOptions detector;
  FaceChoiceOptions face_choice;  ///< which detected face is the user's
  ReinitOptions reinit;
  ShapeFitOptions shape_fit;
  LandmarkSmoothingOptions point_smoothing;
  OneEuroOptions gaze_smoothing{2.0f, 4.0f, 1.0f};
  bool smoothing = true;
  bool failure_check = true;      ///< the SVM of §IV-C; off only for experiments
  float min_ncc = 0.35f;          ///< below this NCC peak the face is lost
  float min_eye_distance_px = 12.f;  ///< smaller faces are reported as too small
  float max_outside_fraction = 0.25f;  ///< landmarks outside the frame before "cut by border"
  float max_scale_jump = 1.25f;   ///< eye-distance ratio between frames before "scale-jump"
  /// While tracking, refit when the box derived from the fit moved more than this
  /// fraction of its side from the seed box (a second dlib pass, ~1.6-5 ms).
  float second_pass_shift = 0.04f;
  float frame_interval_s = 1.f / 30.f;  ///< dt when timestamps are missing or not increasing
  /// A scene cut: the NCC of the previous frame's 32x24 grey thumbnail (its centre,
  /// searched +-4 thumbnail pixels, so a whole-image shift of up to 80 px at 640x480 is
  /// no cut) with this frame's falls below this. The track is dropped (reason
  /// "scene-cut") and the face detected afresh, without the hold of FaceChoiceOptions.
  /// The carphone clip keeps >= 0.99 frame to frame (and its frames jumping 40-80 px
  /// stay above after the shift search); cuts between registry images give <= 0.44.
  /// 0 turns the check off.
  float scene_cut_ncc = 0.6f;
  /// On such a change the track is kept only if the face's NCC search still peaks at
  /// this or more (a person or object passing by changes the image, not the face).
  float scene_cut_keep_ncc = 0.7f;
  /// \brief What is wrong with these options (the first problem found), or nothing.
  Result<void> validate() const;
};

/// \brief The face tracker of §IV: NCC re-initialisation, 68-point alignment, robust
/// 3D pose, failure detection, pupils (eq. 19) and One-Euro smoothing.
///
/// Two ways to drive it. The daemon calls track() on its processing thread every frame;
/// when track() reports no face it runs a Detector on a worker thread and hands the box
/// to acquire() (on the processing thread). Offline tools call process(), which detects
/// inline when needed. One Tracker is not thread-safe; the loaded dlib model is shared
/// read-only by copies made with the same Aligner. No heap allocation per frame in
/// steady state besides OpenCV's reuse of buffers of unchanged size.
class Tracker {
 public:
  /// \brief Loads the landmark model, the 3D shape model and the failure detector; errors
  /// name the missing or corrupt file and how to get it.
  static Result<Tracker> create(const TrackerOptions& options = {});

  /// \brief One frame: re-initialise by NCC from the last face and fit. Never detects:
  /// with no face tracked it returns ok=false, reason "no-face", and needs_detection().
  FaceState track(const cv::Mat& gray, TimestampNs t);
  /// \brief Starts tracking from a detector box in \p gray (two-pass fit).
  FaceState acquire(const cv::Mat& gray, const cv::Rect& box, TimestampNs t);
  /// \brief Starts tracking from the best of several detector boxes found in \p gray
  /// (score_faces(): size, sharpness, centrality and, after a loss, agreement with the
  /// user's last face). While the user was lost less than FaceChoiceOptions::hold_s ago,
  /// faces that are not plausibly the user are not taken: ok=false, reason "other-face".
  /// No boxes: ok=false, reason "no-face".
  FaceState acquire_best(const cv::Mat& gray, std::span<const cv::Rect> boxes, TimestampNs t);
  /// \brief track(), and when it has no face, detection on the same frame then
  /// acquire_best(); while tracking, every FaceChoiceOptions::switch_interval_s a
  /// detection for consider_switch() (inline: offline tools do not mind the time).
  FaceState process(const cv::Mat& gray, TimestampNs t);

  /// \brief Whether a switch check is due for a frame at \p t (tracking, and the last
  /// check at least switch_interval_s ago). The daemon then runs the detector on its
  /// thread and hands the boxes to consider_switch().
  bool wants_switch_check(TimestampNs t) const;
  /// \brief One switch check with the boxes a detector found in \p gray (taken at \p t):
  /// a face FaceChoiceOptions::switch_area_ratio times the tracked one's area, seen on
  /// switch_checks consecutive checks, is acquired; returns its state then, else nothing.
  std::optional<FaceState> consider_switch(const cv::Mat& gray, std::span<const cv::Rect> boxes,
                                           TimestampNs t);
  /// \brief Switches to another face made so far.
  std::int64_t switches() const { return switches_; }

  bool needs_detection() const { return !tracking_; }
  /// \brief Changes the landmark smoothing live (the daemon's `set smoothing`); the
  /// filter keeps its state, so the face does not jump.
  /// Options that do not validate() are refused and the old ones kept.
  Result<void> set_point_smoothing(const LandmarkSmoothingOptions& o) {
    if (auto ok = o.validate(); !ok) return ok;
    options_.point_smoothing = o;
    point_filter_.set_options(o);
    return {};
  }
  const TrackerOptions& options() const { return options_; }
  /// \brief Forgets the face (next frame needs detection).
  void reset();
  /// \brief The last confident face box (detector convention), if any.
  std::optional<cv::Rect2f> last_box() const;
  /// \brief What is remembered of the user since the face was lost (null while tracking,
  /// after reset(), and once a face was acquired again).
  const LostFace* lost_face() const { return lost_ ? &*lost_ : nullptr; }

  Detector& detector() { return detector_; }
  /// \brief Second dlib passes run by track() so far (for benchmarks and tuning).
  std::int64_t second_passes() const { return second_passes_; }
  /// \brief Scene cuts that dropped a track so far.
  std::int64_t scene_cuts() const { return scene_cuts_; }
  /// \brief NCC of the last frame's thumbnail with the one before (1: none before).
  float scene_similarity() const { return thumb_ncc_; }
  const ShapeModel& shape_model() const { return shape_model_; }
  const FailureModel& failure_model() const { return failure_model_; }
  const Aligner& aligner() const { return *aligner_; }

 private:
  Tracker(TrackerOptions options, std::shared_ptr<const Aligner> aligner, ShapeModel shape,
          FailureModel failure);
  static std::optional<cv::Rect2f> valid_input(const cv::Mat& gray, FaceState& out);
  FaceState finish(const cv::Mat& gray, const Shape2D& raw, TrackSource source, TimestampNs t,
                   float ncc);
  FaceState fail(const char* reason, TimestampNs t);
  bool scene_cut(const cv::Mat& gray);  // updates the thumbnails; true on a cut
  void lose(TimestampNs t);  // drops the track, remembering the user's face

  TrackerOptions options_;
  std::shared_ptr<const Aligner> aligner_;
  ShapeModel shape_model_;
  FailureModel failure_model_;
  Detector detector_;
  Reinitializer reinit_;
  LandmarkSmoother point_filter_;
  OneEuro<4> gaze_filter_;

  bool tracking_ = false;
  bool have_last_ = false;  // last_raw_ holds a confident face (for face choice in process())
  Shape2D last_raw_ = Shape2D::Zero();
  ShapeFit last_fit_;
  bool have_fit_ = false;
  float motion_px_ = 0.f;  // recent per-frame motion, decaying maximum
  TimestampNs last_t_ = 0;
  bool have_t_ = false;
  std::int64_t second_passes_ = 0;
  std::optional<LostFace> lost_;
  std::int64_t scene_cuts_ = 0;
  std::int64_t switches_ = 0;
  TimestampNs last_check_ns_ = 0;  // of the last switch check (or acquisition)
  cv::Rect2f switch_box_;          // the larger face seen on the last checks
  int switch_seen_ = 0;            // consecutive checks that saw it
  cv::Mat thumb_, last_thumb_;  // 32x24 grey thumbnails of this and the last frame
  cv::Mat thumb_sample_, thumb_match_;
  float thumb_ncc_ = 1.f;       // between them (1 without a last one)
  FailureFeature feature_;
  cv::Mat scratch_;
};

}  // namespace guise::track
