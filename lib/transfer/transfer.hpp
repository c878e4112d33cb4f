#pragma once

#include <array>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "avatar/avatar.hpp"
#include "core/result.hpp"
#include "track/face_state.hpp"
#include "track/shape_model.hpp"
#include "transfer/fap.hpp"
#include "transfer/lifting.hpp"
#include "transfer/mapping.hpp"
#include "transfer/synthesis.hpp"

namespace guise::transfer {

/// \brief The user's neutral face: pose-normalised shape y-bar and the head pose it was
/// seen in (the reference for the head's translation and scale).
struct UserNeutral {
  track::Shape3D shape = track::Shape3D::Zero();
  RigidPose pose;
};

/// \brief y-bar and pose of one tracked frame (eq. 3 applied to the tracker's points).
UserNeutral neutral_from(const track::FaceState& state);

/// \brief A recorded expression of the user, paired with the avatar keyframe of the same
/// name (semantic term of eq. 9): its pose-normalised shape (y of eq. 3).
struct UserExpression {
  std::string name;
  track::Shape3D shape = track::Shape3D::Zero();
};

/// \brief The expression \p name of one tracked frame; an error when \p state has no face.
Result<UserExpression> expression_from(const std::string& name, const track::FaceState& state);

/// \brief Options of the transfer.
struct TransferOptions {
  /// Weight of ||R - I||^2 in eq. 9 (the paper: 0.001). 1 = generic mapping (R = I),
  /// 0 = purely semantic (truncated SVD, eq. 14).
  float alpha = 0.001f;
  /// Bound on how much R stretches or shrinks any direction of the user's deformation:
  /// its singular values are kept within [1 / max_gain, max_gain] (solve_mapping()). The
  /// synthetic pairs alone give 1.0-2.6; recorded expressions that disagree with them
  /// gave up to 65 unbounded. 0: no bound.
  float max_gain = 3.f;
  /// Directions in which the expression pairs' user changes move less than this (in the
  /// shape's units, mm) are left out of the semantic fit, R keeping them as they are
  /// (solve_mapping()): along them a recorded expression shows the tracker's jitter. The
  /// synthetic pairs alone have none between 1e-4 and 1.4 mm; a recorded joy and surprise
  /// add 0.05-0.64 mm. 0: every direction is fitted.
  float noise_floor = 1.f;
  /// Fraction of the head's translation (relative to its neutral position, in face units)
  /// and of its scale change that moves the avatar; 0 pins the avatar in place.
  float translation_gain = 0.5f;
  float scale_gain = 0.5f;
  /// Rotations are applied relative to the pose the neutral face was captured in.
  bool relative_rotation = true;
  /// Weight of the user's deformation outside the basis, d - Phi Phi^T d (the jaw contour
  /// sliding as the head turns, lid and lip detail the FAPs miss), added to the avatar as
  /// is: the generic transfer for what the semantic mapping cannot see. 0: the basis only.
  float residual_weight = 1.f;
  /// Solve R block by block (solve_mapping_by_block); false: one R over all modes.
  bool block_mapping = true;
  LiftOptions lift;
  /// Expression synthesis M_e; null: the MPEG-4 profiles (synthesize_profile).
  std::shared_ptr<const KrrSynthesis> synthesis;
  /// \brief What is wrong with these options (the first problem found), or nothing.
  Result<void> validate() const;
};

/// \brief Expression transfer of §V: lifting, generic basis, mapping R, eq. 12 and
/// the head pose.
///
/// register_avatar() and register_user() solve what they can (either order; R is re-solved
/// when both are known). apply() is allocation-free and deterministic. Not thread-safe:
/// one thread registers and applies (or guard it); a failed registration leaves the
/// previous state in use.
class Transfer {
 public:
  explicit Transfer(track::ShapeModel model, TransferOptions options = {});
  /// \brief Loads the tracker's shape model from \p model_dir (empty:
  /// track::default_model_dir()).
  static Result<Transfer> create(const std::filesystem::path& model_dir = {},
                                 TransferOptions options = {});

  /// \brief Lifts the avatar's landmarks (eq. 2-3), its keyframes, and q_e (eq. 10).
  Result<void> register_avatar(const avatar::Avatar& avatar);
  /// \brief Sets y-bar, p_e (eq. 11) and solves R (eq. 9). \p expressions: recorded
  /// expressions whose names match avatar keyframes join the semantic term (a pair named
  /// like a synthesised expression replaces the synthetic pair).
  Result<void> register_user(const UserNeutral& neutral,
                             const std::vector<UserExpression>& expressions = {});
  Result<void> register_user(const track::FaceState& neutral,
                             const std::vector<UserExpression>& expressions = {});

  /// \brief The avatar's 2D shape (avatar image pixels) for \p state: eq. 12, then the
  /// user's head pose. Without a registered user, or when !state.ok, the avatar's neutral
  /// landmarks. Allocation-free; bit-identical for the same inputs and registrations.
  track::Shape2D apply(const track::FaceState& state) const;

  bool has_avatar() const { return have_avatar_; }
  bool has_user() const { return have_user_; }
  const Mapping& mapping() const { return r_; }
  const Lifted& avatar_lift() const { return avatar_lift_; }
  const track::ShapeModel& shape_model() const { return model_; }
  const TransferOptions& options() const { return options_; }
  /// \brief Number of expression pairs in the semantic term.
  int semantic_pairs() const { return pairs_; }

 private:
  track::Shape3D synthesize(const track::Shape3D& neutral, int e) const;
  void solve();

  track::ShapeModel model_;
  TransferOptions options_;

  bool have_avatar_ = false;
  Lifted avatar_lift_;
  track::Shape2D avatar_points_ = track::Shape2D::Zero();
  ShapeVec xbar_ = ShapeVec::Zero();
  std::array<Coeffs, 6> q_{};
  std::vector<std::pair<std::string, Coeffs>> avatar_keys_;

  bool have_user_ = false;
  UserNeutral user_;
  ShapeVec ybar_ = ShapeVec::Zero();
  std::array<Coeffs, 6> p_{};
  std::vector<std::pair<std::string, Coeffs>> user_keys_;

  Mapping r_ = Mapping::Identity();
  Eigen::Matrix<float, kShapeDim, kBasisModes> phi_r_;  // Phi R, so apply() is two products
  int pairs_ = 0;
};

/// \brief Options of the automatic neutral capture.
struct NeutralCaptureOptions {
  double window_s = 3.0;       ///< look at the first seconds of tracking
  int min_frames = 15;         ///< ok frames needed before a neutral is given
  float calm_fraction = 0.3f;  ///< the calmest fraction of the frames is averaged
  float max_mouth_openness = 0.2f;  ///< frames with the mouth open wider are skipped
  int capacity = 300;          ///< frames kept at most (preallocated)
  /// \brief What is wrong with these options (the first problem found), or nothing.
  Result<void> validate() const;
};

/// \brief Captures the user's neutral face from the calmest frames of the first seconds:
/// frames whose pose-normalised shape is closest to the per-coordinate median of the
/// window, averaged. Feed it every FaceState; ready() once the window has passed with
/// enough good frames. add() is allocation-free (buffers are preallocated); result()
/// allocates its scratch once. Not thread-safe.
class NeutralCapture {
 public:
  explicit NeutralCapture(NeutralCaptureOptions options = {});
  /// \brief Adds one frame (ignored when !state.ok); returns ready().
  bool add(const track::FaceState& state);
  bool ready() const;
  /// \brief The neutral face; empty before ready().
  std::optional<UserNeutral> result() const;
  void reset();
  int frames() const { return count_; }

 private:
  NeutralCaptureOptions options_;
  std::vector<track::Shape3D> shapes_;
  std::vector<track::Pose> poses_;
  int count_ = 0;
  std::int64_t first_ns_ = 0, last_ns_ = 0;
};

}  // namespace guise::transfer
