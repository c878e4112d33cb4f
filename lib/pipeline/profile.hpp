#pragma once
// The user profile: what guise learns of the user's own face, kept between runs in
// $XDG_DATA_HOME/guise/profile.json, so that the avatar follows a known neutral face from
// the first frame instead of waiting for a fresh one (docs/profile.md).

#include <array>
#include <filesystem>
#include <string>
#include <vector>

#include "core/result.hpp"
#include "track/shape_model.hpp"

namespace guise::pipeline {

/// \brief One recorded expression of the user: its pose-normalised 3D shape (model
/// millimetres, the transfer's y of eq. 3), named like an avatar keyframe.
struct ProfileExpression {
  std::string name;
  track::Shape3D shape = track::Shape3D::Zero();
  std::string captured;  ///< when, ISO 8601 UTC ("2026-12-18T16:54:05Z")

  bool operator==(const ProfileExpression&) const = default;
};

/// \brief The user's calibration.
struct UserProfile {
  static constexpr int kVersion = 1;
  /// The neutral face: its pose-normalised 3D shape; the head's reference pose is not kept
  /// (it is the first face's of each run: the camera may have moved).
  track::Shape3D neutral = track::Shape3D::Zero();
  /// The lids' opening at rest per eye ([0] the right eye, points 36-41), per corner distance.
  std::array<float, 2> eye_openness{0.3f, 0.3f};
  /// The resting pupil per eye, in the renderer's eye frame.
  std::array<std::array<float, 2>, 2> gaze{};
  std::string captured;  ///< when the neutral was captured, ISO 8601 UTC
  std::vector<ProfileExpression> expressions;

  bool operator==(const UserProfile&) const = default;
};

/// \brief $XDG_DATA_HOME/guise/profile.json (default ~/.local/share/guise/profile.json).
std::filesystem::path default_profile_path();

/// \brief Parses profile JSON; errors name \p origin and the JSON path
/// ("profile.json: /neutral/shape/12: expected [x, y, z], finite numbers").
Result<UserProfile> parse_profile(const std::string& text, const std::string& origin);
/// \brief The JSON of \p profile (deterministic: the same profile gives the same bytes).
std::string serialize_profile(const UserProfile& profile);

/// \brief Reads \p path; kNotFound when there is none.
Result<UserProfile> load_profile(const std::filesystem::path& path);
/// \brief Writes \p profile to \p path atomically: a new file beside it, synced, then
/// renamed over it, so a reader sees the old profile or the new one, never a part. Refuses
/// (and touches nothing) when \p path is a folder, a device, a link or anything but a
/// regular file; creates the folder when it is missing.
Result<void> save_profile(const UserProfile& profile, const std::filesystem::path& path);
/// \brief Whether save_profile() may write \p path: refused when it is a folder, a device,
/// a link or anything but a regular file (checked before a long capture starts).
Result<void> check_profile_target(const std::filesystem::path& path);
/// \brief Removes the profile at \p path (nothing to do when there is none); refuses
/// anything but a regular file.
Result<void> remove_profile(const std::filesystem::path& path);

/// \brief The current UTC time, ISO 8601 with seconds ("2026-12-18T16:54:05Z").
std::string utc_now();

}  // namespace guise::pipeline
