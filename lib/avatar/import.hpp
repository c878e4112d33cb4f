#pragma once

#include <filesystem>
#include <string>

#include <opencv2/core/mat.hpp>

#include "avatar/avatar.hpp"
#include "avatar/matte.hpp"
#include "core/result.hpp"
#include "track/aligner.hpp"

namespace guise::avatar {

/// \brief Options of the automatic annotation of a photo.
struct ImportOptions {
  std::string name;      ///< avatar name; empty: the image file's stem
  int face_index = -1;   ///< -1: the largest face; K >= 0: the K-th face, largest first
  /// Border added on every side, as a fraction of the longer image side, so that a face
  /// filling the whole image (a passport crop) still has the context the detector needs.
  float pad_fraction = 0.35f;
  /// Smallest face searched, pixels of the original image (a 90 px face in a 1000 px
  /// scene must be found; dlib's HOG window is 80 px, so the image is upscaled to reach it).
  int min_face_px = 60;
  /// Padded images smaller than this (longer side, pixels) are upscaled first.
  int min_canvas_px = 400;
  /// Padded images larger than this are downscaled (time), unless faces would drop below
  /// min_face_px.
  int max_canvas_px = 2400;
  /// The detector's resized copy is kept under this size (longer side): bounds the time.
  int max_search_px = 3200;
  /// How import_avatar() computes the photo's foreground matte (compute_matte()).
  MatteOptions matte;
  /// \brief What is wrong with these options (the first problem found), or nothing.
  Result<void> validate() const;
};

/// \brief Annotates a human-like face in \p bgr with the tracker's detector and 68-point
/// aligner (pad, rescale, detect, fit with mirror averaging). No face: an error that
/// points to `guisectl annotate`. Pupils are set from the eye landmarks.
Result<Avatar> annotate_image(const cv::Mat& bgr, const ImportOptions& options,
                              const track::Aligner& aligner, const std::string& origin = "image");

/// \brief Reads the photo at \p image_path (PNG/JPEG/PPM) as 8-bit BGR. A folder, an empty
/// file, a file that is not an image and a huge one (refused from its header) each get
/// their own message naming the path. Anything else but a regular file (a FIFO) is decoded
/// as it comes, so the call waits for its writer.
Result<cv::Mat> read_photo(const std::filesystem::path& image_path);

/// \brief annotate_image()s \p bgr, read from \p image_path, and computes its foreground
/// matte (compute_matte(), Avatar::matte). The avatar's name is \p options' name, else the
/// file's stem.
Result<Avatar> import_photo(const cv::Mat& bgr, const std::filesystem::path& image_path,
                            const ImportOptions& options, const track::Aligner& aligner);

/// \brief read_photo() then import_photo().
Result<Avatar> import_avatar(const std::filesystem::path& image_path, const ImportOptions& options,
                             const track::Aligner& aligner);

/// \brief How many faces annotate_image() finds in \p bgr (for `--face K` messages).
int count_faces(const cv::Mat& bgr, const ImportOptions& options);

}  // namespace guise::avatar
