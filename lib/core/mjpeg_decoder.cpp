#include "core/mjpeg_decoder.hpp"

#include <turbojpeg.h>

#include <fmt/format.h>

namespace guise {

MjpegDecoder::MjpegDecoder() : handle_(tjInitDecompress()) {}

MjpegDecoder::~MjpegDecoder() {
  if (handle_) tjDestroy(static_cast<tjhandle>(handle_));
}

void MjpegDecoder::reset() {
  if (handle_) tjDestroy(static_cast<tjhandle>(handle_));
  handle_ = tjInitDecompress();
}

Result<cv::Size> MjpegDecoder::peek_size(std::span<const std::uint8_t> jpeg) {
  if (!handle_) return make_error(Errc::kInternal, "libjpeg-turbo: cannot create a decompressor");
  int w = 0, h = 0, subsamp = 0, colorspace = 0;
  if (tjDecompressHeader3(static_cast<tjhandle>(handle_), jpeg.data(),
                          static_cast<unsigned long>(jpeg.size()), &w, &h, &subsamp,
                          &colorspace) != 0) {
    Error e = make_error(Errc::kCorrupt, fmt::format("not a JPEG frame ({} bytes): {}", jpeg.size(),
                                                     tjGetErrorStr2(static_cast<tjhandle>(handle_))));
    reset();
    return e;
  }
  // A JPEG cut off before its frame header (SOF) passes tjDecompressHeader3 with size 0x0.
  if (w <= 0 || h <= 0) {
    return make_error(Errc::kCorrupt, fmt::format("not a JPEG frame ({} bytes): no frame header "
                                                  "(image size {}x{})", jpeg.size(), w, h));
  }
  return cv::Size(w, h);
}

Result<void> MjpegDecoder::decode(std::span<const std::uint8_t> jpeg, cv::Mat& bgr) {
  auto size = peek_size(jpeg);
  if (!size) return size.error();
  bgr.create(size->height, size->width, CV_8UC3);
  if (tjDecompress2(static_cast<tjhandle>(handle_), jpeg.data(),
                    static_cast<unsigned long>(jpeg.size()), bgr.data, size->width,
                    static_cast<int>(bgr.step[0]), size->height, TJPF_BGR,
                    TJFLAG_FASTDCT | TJFLAG_NOREALLOC) != 0) {
    // Warnings (a truncated frame) still give a usable image; errors do not.
    if (tjGetErrorCode(static_cast<tjhandle>(handle_)) == TJERR_FATAL) {
      Error e = make_error(Errc::kCorrupt, fmt::format("corrupt JPEG frame: {}",
                                                       tjGetErrorStr2(static_cast<tjhandle>(handle_))));
      reset();
      return e;
    }
  }
  return {};
}

}  // namespace guise
