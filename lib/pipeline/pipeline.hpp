#pragma once

#include <filesystem>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include <opencv2/core.hpp>

#include "avatar/avatar.hpp"
#include "core/frame.hpp"
#include "core/result.hpp"
#include "io/sink.hpp"
#include "render/avatar_renderer.hpp"
#include "render/framing.hpp"
#include "track/face_state.hpp"
#include "track/tracker.hpp"
#include "pipeline/expression_capture.hpp"
#include "pipeline/profile.hpp"
#include "transfer/transfer.hpp"

namespace guise::pipeline {

/// \brief What the per-frame chain needs to know.
struct Settings {
  io::OutputFormat output;
  render::Framing framing = render::Framing::kPortrait;
  cv::Scalar background{0, 0, 0};  ///< letterbox bars
  /// What shows behind the head (config render.background); kKeep: the avatar's choice.
  render::Background background_override;
  std::string avatar = "mask";
  std::filesystem::path avatar_dir;
  render::Backend backend = render::Backend::kAuto;
  render::MouthMode mouth = render::MouthMode::kUser;
  float alpha = 0.001f;          ///< eq. 9
  /// TransferOptions::residual_weight: the user's deformation outside the basis.
  float residual_weight = 1.f;
  bool block_mapping = true;  ///< TransferOptions::block_mapping
  float pose_damping = 0.f;      ///< 0 follows the head's translation, 1 pins the avatar
  /// Landmark One-Euro filter (config tracking.smoothing / smoothing_beta): cutoff at rest
  /// in Hz, and its gain per eye distance per second of motion.
  float smoothing_hz = 1.f;
  float smoothing_beta = 24.f;
  /// Strength of the expression texture basis (models/texture_basis.txt), 0 = off.
  float texture_weight = 1.f;
  /// The tracker works on a copy of the camera frame at most this wide (docs/design.md: ~640).
  int tracking_width = 640;
  /// Per-frame fraction of the way back to the neutral pose once the face is lost
  /// (0.2: about 90% after 10 frames, a third of a second at 30 fps).
  float ease_to_neutral = 0.2f;
  /// Switching to another face (config tracking.switch_area_ratio, switch_checks;
  /// track::FaceChoiceOptions): a face this many times the tracked one's area, seen on
  /// this many consecutive checks 0.5 s apart, takes over.
  float switch_area_ratio = 1.5f;
  int switch_checks = 2;
  /// Frames over which the avatar eases from the old face's pose to the new one's after
  /// a switch (no jump).
  int switch_ease_frames = 10;
  /// On a photo avatar the lids follow the user's eye openness relative to their neutral,
  /// as the camera shows it, with its change scaled by this: the avatar's own opening per
  /// corner distance times 1 + gain (relative - 1). 2: an independent landmarker then reads
  /// the photo's lids moving as much as the driver's (docs/rendering.md, "Eyes on photos").
  float photo_lid_gain = 2.f;
  /// On a photo avatar the pupils move this many times as far from the avatar's own
  /// (relative to the eye corners) as the tracker reads the user's moving from their
  /// resting gaze. 2: the pupil reading under-reads an iris' move on both faces, so an
  /// independent landmarker then reads the photo's gaze moving about as far as the
  /// driver's (docs/rendering.md, "Gaze on photos"). Drawings keep 1.
  float photo_gaze_gain = 2.f;
};

/// \brief One frame, end to end, synchronously: camera frame -> tracker (face state) ->
/// transfer (avatar shape) -> renderer (rendered frame). Used live by guised (from its
/// processing thread) and offline by `guisectl replay`, so both produce the same frames.
///
/// Face detection: offline (the default) it runs inline when the tracker has no face. The
/// daemon sets deferred detection: then process() only tracks, needs_detection() says
/// when a detector should look at tracking_image() (on another thread), and acquire()
/// hands its box back.
///
/// Output frames come from a pool owned here; the pipeline must outlive them. Not
/// thread-safe: one thread calls process() / neutral() / use_avatar() / acquire().
class Pipeline {
 public:
  static Result<std::unique_ptr<Pipeline>> create(const Settings& settings);

  /// \brief Renders the avatar driven by \p camera. Camera pixels reach the result only
  /// through the oral-cavity compositor, gated by the tracker's confidence. A camera frame
  /// of another size than the last (the camera switched resolution) restarts tracking:
  /// the face is detected again at the new size; the output size never changes.
  Result<RenderedFrame> process(const CameraFrame& camera);
  /// \brief The avatar in its neutral pose (no face yet, camera stalled, paused); resets
  /// the eased pose so the next face starts from neutral.
  Result<RenderedFrame> neutral();
  /// \brief The last pose again with the current avatar (after a switch, so the new avatar
  /// shows at the next output tick rather than after the next camera frame).
  Result<RenderedFrame> rerender();

  /// \brief Switches avatar; on error the current avatar stays in use.
  Result<void> use_avatar(std::string_view ref);
  /// \brief Switches to an avatar loaded elsewhere. On error the current avatar stays.
  Result<void> use_avatar(avatar::Avatar avatar);
  /// \brief Loads an avatar reference the way use_avatar() would, without switching.
  /// Reads only settings fixed at creation: callable from another thread.
  Result<avatar::Avatar> load(std::string_view ref) const;
  /// \brief Forgets the user's neutral face; it is captured again from the next calm
  /// frames. \p save (`guisectl calibrate`): when that capture completes, the new neutral
  /// becomes the profile (its expressions kept) and take_captured_profile() hands it out
  /// once, for the caller to save. A profile in use is set aside either way.
  void recalibrate(bool save = false);
  /// \brief Uses \p profile: from the next face on, its neutral shape, resting lids and
  /// gaze replace the capture (the avatar follows at once), and its expressions join the
  /// transfer's semantic term. The head's reference pose is still the first face's.
  void use_profile(UserProfile profile);
  /// \brief Stops using the profile (`guisectl calibrate --reset`): the neutral is captured
  /// afresh, as with no profile.
  void forget_profile();
  /// \brief The profile in use, if any.
  const std::optional<UserProfile>& profile() const { return profile_; }
  /// \brief The profile a recalibrate(true) capture or an expression capture made, once,
  /// when it completes.
  std::optional<UserProfile> take_captured_profile();
  /// \brief `guisectl calibrate --expressions`: the guided capture of the neutral face and
  /// \p names (ExpressionCapture; none: the avatar's keyframes, or without any the six
  /// basic expressions), on the frames processed from now on. When it succeeds,
  /// its profile is used at once and handed out by take_captured_profile(); when it fails
  /// (or is cancelled) nothing changes.
  Result<void> start_expression_capture(std::vector<std::string> names,
                                        ExpressionCaptureOptions options = {});
  void cancel_expression_capture();
  bool capturing_expressions() const { return expression_capture_.has_value(); }
  /// \brief What the expression capture said since the last call (prompts, countdowns,
  /// acceptances, refusals with their reasons, the end).
  std::vector<CaptureEvent> take_capture_events();

  void set_deferred_detection(bool deferred) { deferred_detection_ = deferred; }
  bool needs_detection() const { return tracker_.needs_detection(); }
  /// \brief The gray image the tracker last saw (what a detector should search).
  const cv::Mat& tracking_image() const { return gray_; }
  TimestampNs tracking_time() const { return gray_time_; }
  /// \brief Starts tracking from a detector box found in \p gray (tracking-image pixels).
  /// Ignored when \p gray is not the size of the current tracking image: the detector
  /// looked at a frame from before the camera switched resolution.
  /// The tracker may decline the box: a small face elsewhere while the user was lost
  /// only briefly (track::Tracker::acquire_best()).
  void acquire(const cv::Rect& box, const cv::Mat& gray, TimestampNs t);
  /// \brief The same with every box the detector found: the tracker picks the user's.
  /// While a face is tracked, the boxes are a switch check instead
  /// (track::Tracker::consider_switch(); no box counts as a check that saw none). With no
  /// face tracked and no box, nothing changes: the frames say the face is lost already.
  void acquire(std::span<const cv::Rect> boxes, const cv::Mat& gray, TimestampNs t);
  /// \brief Whether a switch check is due: the daemon's detection thread should then look
  /// at tracking_image() too (about every 0.5 s while a face is tracked) and hand all
  /// its boxes to acquire().
  bool wants_switch_check() const { return tracker_.wants_switch_check(gray_time_); }
  /// \brief How often tracking switched to a clearly larger face so far.
  std::int64_t face_switches() const { return tracker_.switches(); }

  const std::string& avatar_name() const { return avatar_->name; }
  /// \brief The tracker's aligner, fixed at creation: fit() is const and reentrant, so
  /// another thread may use it (the daemon annotates imported photos with it).
  const track::Aligner& aligner() const { return tracker_.aligner(); }
  const Settings& settings() const { return settings_; }
  const track::FaceState& face() const { return face_; }
  /// \brief What the last rendered frame showed: the avatar's shape (output pixels), pupils,
  /// lid and mouth openings.
  const render::RenderInput& shown() const { return input_; }
  /// \brief Tracking-image pixels per camera pixel of the last frame.
  float tracking_scale() const { return tracking_scale_; }
  bool user_registered() const { return transfer_.has_user() && neutral_captured_; }
  std::string renderer_description() const { return renderer_->backend_description(); }
  /// \brief The sequence number the next rendered frame will carry.
  std::uint64_t next_sequence() const { return sequence_; }
  /// \brief Live settings (the daemon's `set`): mouth mode, alpha, pose damping.
  void set_mouth(render::MouthMode mode);
  /// \brief Re-solves the transfer with new eq. 9 alpha and pose damping (a few ms).
  Result<void> set_transfer(float alpha, float pose_damping);
  /// \brief Changes what shows behind the head from the next frame on.
  void set_background(const render::Background& background);
  /// \brief Changes the landmark smoothing (config tracking.smoothing, smoothing_beta).
  Result<void> set_smoothing(float min_cutoff_hz, float beta);
  /// \brief Strength of the texture basis (0..1), from the next frame on.
  Result<void> set_texture_weight(float weight);
  /// \brief The renderer (read-only: its YUYV conversion, texture state).
  const render::AvatarRenderer& renderer() const { return *renderer_; }

 private:
  Pipeline(const Settings& settings, track::Tracker tracker, transfer::Transfer transfer,
           std::unique_ptr<render::AvatarRenderer> renderer);
  Result<RenderedFrame> acquire_frame(TimestampNs timestamp);
  Result<RenderedFrame> render(const render::OralCavityInput* oral, TimestampNs t);
  void drive_from_face(const track::FaceState& face);
  /// The profile's expressions while it applies to the tracked person, else none.
  const std::vector<transfer::UserExpression>& active_expressions() const;
  /// The profile's neutral shape, lids and gaze replace the user's (user_neutral_ set).
  void take_profile_neutral();
  void feed_expression_capture();
  void ease_to_neutral();

  Settings settings_;
  BufferPool pool_;
  /// YUYV of each output frame, converted here (the renderer knows what changed) so the
  /// sinks do not convert it again; null unless the output format is YUYV.
  std::unique_ptr<BufferPool> yuyv_pool_;
  track::Tracker tracker_;
  transfer::Transfer transfer_;
  transfer::NeutralCapture capture_;
  std::unique_ptr<render::AvatarRenderer> renderer_;
  // The renderer keeps a pointer to the avatar: it lives on the heap so a switch can
  // prepare the new one before the old one goes.
  std::unique_ptr<avatar::Avatar> avatar_;
  bool deferred_detection_ = false;
  bool neutral_captured_ = false;
  std::optional<transfer::UserNeutral> user_neutral_;
  std::optional<UserProfile> profile_;     ///< in use: applied at the next first face
  bool profile_applies_ = false;           ///< false after a switch to another person
  std::vector<transfer::UserExpression> user_expressions_;  ///< the profile's, for the transfer
  bool save_capture_ = false;              ///< recalibrate(true) is capturing
  std::optional<UserProfile> captured_profile_;
  std::optional<ExpressionCapture> expression_capture_;
  std::vector<CaptureEvent> capture_events_;
  std::array<float, 2> neutral_openness_{0.3f, 0.3f};
  int openness_samples_ = 0;
  /// The user's resting pupil position (render eye frame) over the same calm frames, so
  /// the avatar's pupils sit where its own do while the user looks as usual.
  std::array<cv::Point2f, 2> neutral_gaze_{};
  std::array<int, 2> gaze_samples_{0, 0};
  std::array<cv::Point2f, 2> avatar_gaze_{};  ///< the avatar's own pupils (neutral_input())

  cv::Mat gray_, gray_full_;
  TimestampNs gray_time_ = 0;
  float tracking_scale_ = 1.f;  ///< tracking-image pixels per camera pixel
  cv::Size camera_size_;        ///< of the last camera frame; a change restarts tracking
  track::FaceState face_;
  render::RenderInput input_;   ///< the pose shown; eased to neutral when the face is lost
  avatar::Landmarks user_points_;  ///< camera coordinates, for the oral cavity
  std::uint64_t sequence_ = 0;  ///< every rendered frame gets the next number
  std::int64_t switches_seen_ = 0;  ///< tracker switches already eased over
  render::RenderInput switch_from_;  ///< the pose shown when the tracker switched faces
  int switch_frames_ = 0;            ///< frames of the ease still to go
};

}  // namespace guise::pipeline
