#pragma once

#include <cstdint>
#include <string>

#include <opencv2/core/mat.hpp>

#include "avatar/avatar.hpp"
#include "core/result.hpp"

namespace guise::avatar {

/// \brief Options of compute_matte(). The defaults are what `guisectl avatar import` uses.
struct MatteOptions {
  /// GrabCut runs on a copy whose longer side is at most this (pixels): bounds the time
  /// whatever the photo's size (smaller photos are used as they are).
  int work_px = 360;
  /// GrabCut's iterations (colour models re-estimated, graph cut redone).
  int iterations = 4;
  /// Seed of cv::theRNG() for GrabCut's k-means: the matte is deterministic.
  std::uint64_t seed = 0x6d61747465ULL;
  /// Edge refinement: guided-filter radius in pixels of the work copy, and its
  /// regulariser (guide intensities in [0, 1]); larger: softer, wider edges.
  float edge_radius = 2.0f;
  double edge_eps = 2e-3;
  /// The edge refinement runs at most at this size (longer side); bigger photos get the
  /// refined matte upsampled.
  int refine_px = 1600;

  /// \brief An error naming the bad field, or nothing.
  Result<void> validate() const;
};

/// \brief The photo's foreground matte: head, hair, ears, neck and shoulders against the
/// background, computed from the image and its 68 landmarks.
///
/// GrabCut on a downscaled copy, seeded from the face: the face hull (jaw and brows,
/// shrunk) is sure person; the head around it (forehead, hair, ears) and, when the face
/// goes on into a neck, a neck and shoulder region below the chin down to the bottom edge
/// are probable person; sure background lies only far from the head and shoulders, so a
/// tight crop whose hair or shoulders touch the border keeps them. A head that ends at
/// its jaw line (a drawing, a mask: high colour contrast across the jaw) gets no body;
/// if its jaw line is drawn in one ink, a stroke round the head, the matte is what that
/// stroke encloses (found along rays from the face, no GrabCut).
/// The colour models are learnt from the confident zones only (face, forehead, neck and
/// chest; beside and above the head), then GrabCut iterates. Grey photos get a local
/// texture channel. The cut is cleaned (the parts connected to the face, holes filled),
/// redone at full size in a band along its outline, and given soft edges by a guided
/// filter on the photo's grey levels.
///
/// \return CV_8UC1 of \p bgr's size, 255 = person, 0 = background, soft at the edge.
/// Deterministic (cv::theRNG() is seeded, and restored after). About 0.5-0.7 s of CPU for
/// a 512x512 photo, 10 ms for a drawing with an outline stroke; bounded for big ones
/// (work_px, refine_px).
Result<cv::Mat> compute_matte(const cv::Mat& bgr, const Landmarks& landmarks,
                              const MatteOptions& options = {});

/// \brief Checks that \p matte (at JSON path \p where) fits an image of \p image_size:
/// 8-bit, one channel, the same size.
Result<void> validate_matte(const cv::Mat& matte, cv::Size image_size, const std::string& where);

/// \brief Guided filter (He, Sun and Tang 2010) of \p src guided by \p guide, both CV_32FC1
/// of one size, box radius \p radius, regulariser \p eps. Edge-preserving smoothing that
/// follows the guide's edges (soft hair edges from a hard cut).
cv::Mat guided_filter(const cv::Mat& guide, const cv::Mat& src, int radius, double eps);

}  // namespace guise::avatar
