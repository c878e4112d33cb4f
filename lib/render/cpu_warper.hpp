#pragma once

#include <opencv2/core.hpp>
#include <vector>

#include "render/mesh.hpp"

namespace guise::render {

/// \brief Piecewise-affine warp of the framed avatar texture on the CPU.
///
/// Per frame the triangles that moved are rasterised, by id, into a 16-bit map of the
/// output frame, each pixel gets its triangle's inverse affine map, and one cv::remap
/// samples the texture. Pixels outside the moved triangles come from the texture as they
/// are (the cached neutral frame). Allocation-free after set_mesh(). One thread at a time.
class CpuWarper {
 public:
  /// \brief Takes the mesh and the framed texture (BGR, the mesh's frame size). Allocates.
  void set_mesh(const Mesh& mesh, const cv::Mat& texture);
  /// \brief Renders the texture warped so mesh vertex i lands on \p targets[i] into \p out
  /// (BGR, frame size, already allocated).
  void warp(const std::vector<cv::Point2f>& targets, cv::Mat& out);
  /// \brief warp() sampling \p source (BGR, frame size: the texture with changes inside
  /// \p changed, e.g. the texture basis' wrinkles) instead of the texture; \p changed is
  /// re-rendered even where no triangle moved. Outside the region the texture is copied.
  void warp(const std::vector<cv::Point2f>& targets, const cv::Mat& source, cv::Rect changed,
            cv::Mat& out);
  /// \brief The bounding box re-rendered by the last warp() (empty when nothing moved).
  cv::Rect last_region() const { return region_; }

 private:
  const Mesh* mesh_ = nullptr;
  cv::Mat texture_;
  cv::Mat ids_;     // CV_16U, 0 = a fixed triangle (identity)
  cv::Mat map_xy_;  // CV_16SC2 integer source coordinates
  cv::Mat map_a_;   // CV_16UC1 interpolation table index (cv::remap's fixed-point maps)
  std::vector<cv::Matx23f> inverse_;  // per triangle id: output -> texture
  cv::Rect region_;
};

}  // namespace guise::render
