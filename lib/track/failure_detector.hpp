#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "core/result.hpp"
#include "track/face_state.hpp"

namespace guise::track {

/// \brief Side of the shape-normalised face patch the SVM reads.
inline constexpr int kFailurePatch = 32;
inline constexpr int kFailureDims = kFailurePatch * kFailurePatch;
using FailureFeature = Eigen::Matrix<float, kFailureDims, 1>;

/// \brief The reference frame of the patch: the model's mean frontal shape (x, y),
/// scaled so the outer eye corners are 16 px apart and centred in the patch.
Shape2D failure_reference_shape(const Shape3D& model_mean);

/// \brief Normalised raw pixels of the face shape-normalised by the least-squares affine
/// map from \p points to \p reference (zero mean, unit norm). Returns false (and leaves
/// \p out undefined) when the patch, or its inner face (eyes to lower lip), is flat:
/// no face texture to judge (the tracker reports "flat-face-region").
bool failure_features(const cv::Mat& gray, const Shape2D& points, const Shape2D& reference,
                      FailureFeature& out, cv::Mat& scratch);

/// \brief A trained linear SVM over failure_features() (§IV-C).
struct FailureModel {
  Shape2D reference = Shape2D::Zero();  ///< failure_reference_shape() used in training
  FailureFeature w = FailureFeature::Zero();
  float bias = 0.f;       ///< decision = w . f + bias
  float threshold = 0.f;  ///< aligned when decision >= threshold (chosen on held-out data)
  float decision(const FailureFeature& f) const { return w.dot(f) + bias; }
};

Result<FailureModel> load_failure_model(const std::filesystem::path& path);
std::string serialize_failure_model(const FailureModel& m);
Result<FailureModel> parse_failure_model(const std::string& text, const std::string& origin);

}  // namespace guise::track
