#pragma once
// Training of the failure detector (models/train_failure_detector, the byte-for-byte
// rebuild test): not part of guised, which only loads the trained model.

#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "track/aligner.hpp"
#include "track/detector.hpp"
#include "track/failure_detector.hpp"

namespace guise::track {

/// \brief One training image (gray) and whether it is held out for the threshold.
struct FailureTrainingImage {
  cv::Mat gray;
  bool held_out = false;
  /// Extra copies with random rotation, scale, gain, offset, noise and blur (photos:
  /// one image each, so they need the variety that the video's frames have).
  int augmentations = 0;
  /// A drawn or rendered face (a cartoon, a mask), not a photograph: its held-out fits are
  /// counted apart, and the threshold must accept them as it does real faces.
  bool drawn = false;
  std::string name;
};

/// \brief The kinds of held-out positives the report counts apart.
enum class HeldOutKind { kReal, kLowLight, kDrawn };
inline constexpr int kHeldOutKinds = 3;

/// \brief Counts from one training run, for the tool's report and docs/models.md.
struct FailureTrainingReport {
  int images = 0, images_without_face = 0;
  int train_pos = 0, train_neg = 0, held_pos = 0, held_neg = 0;
  float held_pos_accept = 0.f;  ///< fraction of held-out positives accepted at the threshold
  float held_neg_reject = 0.f;  ///< fraction of held-out negatives rejected
  /// Per HeldOutKind: held-out positives and the fraction accepted. kReal: photographs and
  /// video frames as they are (and their mild augmentations); kLowLight: real faces darkened
  /// (gamma, low gain) with sensor noise; kDrawn: drawn faces, all augmentations.
  int held_pos_of[kHeldOutKinds] = {};
  float held_accept_of[kHeldOutKinds] = {};
};

/// \brief Trains the failure detector the paper's way: positives are the converged fits
/// started from the detector box (and from slightly perturbed boxes that converge to the
/// same shape), negatives are fits started from strongly perturbed boxes that converged
/// far (NME > 0.15) from it. Each image is also used mirrored, and photographs and drawings
/// are augmented (rotation, scale, gain, gamma, blur, noise; some copies dark and noisy
/// as in a dim room). The threshold is the highest that still accepts 98% of the held-out
/// positives of each kind (real, low light, drawn) on its own, so that the many frames of
/// one held-out video cannot set it alone. Deterministic for a given \p seed and inputs.
FailureModel train_failure_detector(const std::vector<FailureTrainingImage>& images,
                                    const Shape2D& reference, const Aligner& aligner,
                                    Detector& detector,
                                    std::uint32_t seed, FailureTrainingReport* report = nullptr);

}  // namespace guise::track
