#pragma once

#include <array>
#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include "avatar/avatar.hpp"
#include "core/result.hpp"

namespace guise::render {

/// \brief How a mesh vertex moves when the face moves.
enum class VertexKind : std::uint8_t {
  kLandmark,  ///< one of the 68 points: follows the target shape
  kHead,      ///< forehead, ears, neck: follows the face's similarity transform
  kOuter,     ///< hair, shoulders: anchored (the head moves inside this ring)
  kBorder,    ///< the output frame's border: fixed
};

/// \brief A triangle mesh over the framed avatar, in output-frame pixel coordinates
/// (OpenCV convention: pixel centres at integers). Vertices [0, 68) are the landmarks in
/// iBUG order; the rest are support points. The border vertices lie half a pixel outside
/// the frame so the mesh covers every pixel centre in both OpenCV's and GL's convention.
struct Mesh {
  cv::Size frame;
  std::vector<cv::Point2f> vertices;  ///< neutral positions (the framed avatar)
  std::vector<VertexKind> kinds;      ///< one per vertex
  /// Per vertex, how much of the head's motion a support point follows (0 for the border,
  /// falling towards the frame edge so nothing crosses it).
  std::vector<float> mobility;
  /// Per vertex, Shepard weights over the face outline (landmarks 0-26): a head-ring point
  /// also follows the outline's deviation from the similarity (the jaw dropping moves the
  /// neck, raised brows move the forehead).
  std::vector<std::array<float, 27>> outline_weights;
  std::vector<std::array<int, 3>>
      triangles;                          ///< counter-clockwise on screen (positive area, y down)
  std::vector<std::uint8_t> inner_mouth;  ///< per triangle: 1 inside the inner lips (60-67)
};

/// \brief Delaunay mesh over the framed landmarks \p framed plus support points (two rings
/// round the face, the frame border). Refuses non-finite or collapsed landmarks.
Result<Mesh> build_mesh(const avatar::Landmarks& framed, cv::Size frame);

/// \brief A 2D similarity x -> s R x + t as a 2x3 matrix (float).
using Similarity = cv::Matx23f;

/// \brief Least-squares similarity (no reflection) taking the rigid points of \p from
/// (eye corners, nose, upper jaw) to those of \p to.
Similarity fit_face_similarity(const avatar::Landmarks& from, const avatar::Landmarks& to);

/// \brief Target positions of every mesh vertex: landmarks from \p target, support points
/// moved by the face's similarity, border fixed. \p out is resized to the vertex count
/// (allocation-free once sized).
void mesh_targets(const Mesh& mesh, const avatar::Landmarks& target, std::vector<cv::Point2f>& out);

/// \brief Twice the signed area of triangle \p t with vertex positions \p p (positive =
/// counter-clockwise on screen).
double signed_area2(const std::vector<cv::Point2f>& p, const std::array<int, 3>& t);

}  // namespace guise::render
