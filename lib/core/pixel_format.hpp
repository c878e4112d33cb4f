#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include <opencv2/core/mat.hpp>

#include "core/result.hpp"

namespace guise {

/// \brief Pixel formats guise reads from cameras or writes to sinks.
enum class PixelFormat : std::uint8_t { kBgr24, kGray8, kYuyv, kI420, kNv12, kMjpeg };

/// \brief The formats a camera is read in and decoded to BGR, in the order automatic
/// selection tries them: the one list behind capture, config `camera.format` and its docs.
/// I420 comes last: cameras rarely offer it, but v4l2loopback producers (and guise's own
/// i420 output) do.
inline constexpr PixelFormat kCaptureFormats[] = {PixelFormat::kYuyv, PixelFormat::kMjpeg,
                                                  PixelFormat::kNv12, PixelFormat::kI420};
/// \brief The formats the sinks write (config `output.format`).
inline constexpr PixelFormat kOutputFormats[] = {PixelFormat::kYuyv, PixelFormat::kI420};

const char* to_string(PixelFormat format);
/// \brief The format named \p name (also the common aliases yu12, yuy2, mjpg, jpeg); an
/// unknown name is an error that lists the names.
Result<PixelFormat> parse_pixel_format(std::string_view name);
/// \brief V4L2 fourcc of \p format (V4L2_PIX_FMT_*), 0 for kBgr24's BGR3 etc.
std::uint32_t to_fourcc(PixelFormat format);
std::optional<PixelFormat> from_fourcc(std::uint32_t fourcc);
std::string fourcc_string(std::uint32_t fourcc);

/// \brief Bytes of one packed frame of \p format (0 for compressed formats).
std::size_t frame_bytes(PixelFormat format, int width, int height);

/// \brief Converts BGR to packed YUYV 4:2:2 (BT.601, limited range) into \p out.
///
/// \p out must hold frame_bytes(kYuyv, w, h) bytes; \p scratch is reused between
/// calls (no allocation once sized). Width must be even.
void bgr_to_yuyv(const cv::Mat& bgr, std::span<std::uint8_t> out, cv::Mat& scratch);

/// \brief Converts BGR to planar I420 (BT.601, limited range) into \p out.
///
/// \p out must hold frame_bytes(kI420, w, h) bytes. Width and height must be even.
void bgr_to_i420(const cv::Mat& bgr, std::span<std::uint8_t> out);

/// \brief Converts a raw (uncompressed) camera buffer to BGR into \p bgr (sized by caller).
/// \return false if \p format is compressed or \p data is too short.
bool raw_to_bgr(PixelFormat format, std::span<const std::uint8_t> data, int width, int height,
                cv::Mat& bgr);

}  // namespace guise
