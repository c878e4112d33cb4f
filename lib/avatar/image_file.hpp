#pragma once

#include <filesystem>

#include <opencv2/core/mat.hpp>

#include "core/result.hpp"

namespace guise::avatar {

/// The largest image side guise decodes (avatar images, backgrounds): past it, a decoded
/// picture would take gigabytes (a 20000x20000 PNG is 1.2 GB as BGR).
inline constexpr int kMaxImageSide = 16384;

/// \brief The pixel size written in the header of the PNG, JPEG, PPM/PGM or BMP file \p path,
/// read without decoding the picture; an error for a file that is none of these or whose
/// header is cut short.
Result<cv::Size> image_file_size(const std::filesystem::path& path);

/// \brief Decodes the image file \p path (cv::imread \p flags) only after its header said
/// it is at most kMaxImageSide per side and the path is a regular file, so a huge or
/// special file is refused with bounded memory and time. Errors name the path and say what
/// to do; \p what says what the image is for ("avatar image", "background image").
Result<cv::Mat> read_image_file(const std::filesystem::path& path, int flags, const char* what);

}  // namespace guise::avatar
