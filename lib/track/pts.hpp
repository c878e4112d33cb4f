#pragma once

#include <filesystem>
#include <string>
#include <string_view>

#include "core/result.hpp"
#include "track/face_state.hpp"

namespace guise::track {

/// \brief Reads a 68-point .pts file (the iBUG/menpo format: "version", "n_points",
/// "{", one "x y" per line, "}"). Coordinates in the file are 1-based; the result is in
/// 0-based pixel coordinates (OpenCV's and dlib's).
Result<Shape2D> read_pts(const std::filesystem::path& path);

/// \brief Parses the text of a .pts file (as read_pts()); \p origin names it in messages.
Result<Shape2D> parse_pts(std::string_view text, const std::string& origin);

/// \brief Normalised mean error: mean point distance / outer-eye-corner distance (36-45)
/// of \p truth.
float nme(const Shape2D& fitted, const Shape2D& truth);

/// \brief The iBUG-68 index of each point's mirror image (left/right swapped).
const std::array<int, kNumPoints>& mirror_permutation();

/// \brief \p s mirrored about x = (width - 1) / 2 with point labels swapped, i.e. the
/// annotation of the horizontally flipped image of width \p width.
Shape2D mirror_shape(const Shape2D& s, int width);

}  // namespace guise::track
