#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

#include "core/result.hpp"

namespace guise::track {

/// \brief How the tracker decides which detected face is the user's (docs/tracking.md,
/// "Which face is the user").
struct FaceChoiceOptions {
  /// Bonus for a sharp face (variance of the Laplacian relative to the contrast, in a
  /// 64x64 copy of the box), at most this many doublings of area.
  float sharpness_weight = 0.5f;
  /// Bonus for a face at the image centre, at most this many doublings of area.
  float centrality_weight = 0.5f;
  /// After a loss: bonus for a face where the user was (centre within a box side),
  /// of the user's size, and that looks like the user (NCC with the last template).
  float position_weight = 1.0f;
  float size_weight = 0.5f;
  float appearance_weight = 1.0f;
  /// After a loss, for this long a face that is not plausibly the user (over a box side
  /// away from where the user was and under half the user's area) is not taken:
  /// a background face does not take over while the user is briefly hidden.
  float hold_s = 1.5f;
  /// While tracking, every switch_interval_s (frame time) a detection looks for a clearly
  /// better face: one at least switch_area_ratio times the tracked face's area, not
  /// overlapping it, seen in the same place on switch_checks consecutive checks, takes
  /// over. Never a smaller face. A face shown for less than (switch_checks - 1) checks'
  /// interval is never taken.
  float switch_area_ratio = 1.5f;
  int switch_checks = 2;
  float switch_interval_s = 0.5f;
  /// \brief What is wrong with these options (the first problem found), or nothing.
  Result<void> validate() const;
};

/// \brief What the tracker remembers of the user's face once it is lost.
struct LostFace {
  cv::Rect2f box;       ///< the last confident face box (detector convention)
  cv::Mat appearance;   ///< its NCC template (may be empty)
  std::int64_t lost_ns = 0;  ///< timestamp of the frame where the face was lost
};

/// \brief One detector box and the terms of its score.
struct FaceCandidate {
  cv::Rect box;
  float area = 0.f;        ///< log2 of the box's fraction of the image
  float sharpness = 0.f;   ///< 0..1
  float centrality = 0.f;  ///< 0..1 (1 at the image centre)
  float position = 0.f;    ///< 0..1, after a loss: closeness to the user's last box
  float size = 0.f;        ///< 0..1, after a loss: area agreement with it
  float appearance = 0.f;  ///< NCC with the user's last template (after a loss), -1..1
  float score = 0.f;       ///< the weighted sum: higher is more likely the user
  bool plausible = true;   ///< after a loss: could be the user (see FaceChoiceOptions::hold_s)
};

/// \brief Scores each of \p boxes in \p gray (CV_8UC1). With \p lost (the user's last
/// face), the agreement terms are added and `plausible` set. Boxes wholly outside the
/// image are dropped.
std::vector<FaceCandidate> score_faces(const cv::Mat& gray, std::span<const cv::Rect> boxes,
                                       const LostFace* lost, const FaceChoiceOptions& options);

/// \brief Variance of the Laplacian over the intensity variance in a 64x64 copy of \p box:
/// about 0.3-1 for an in-focus face, under 0.05 for a blurred one.
float sharpness_ratio(const cv::Mat& gray, const cv::Rect& box);

}  // namespace guise::track
