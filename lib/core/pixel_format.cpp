#include "core/pixel_format.hpp"

#include <linux/videodev2.h>

#include <cstring>
#include <string>

#include <opencv2/imgproc.hpp>

namespace guise {

const char* to_string(PixelFormat format) {
  switch (format) {
    case PixelFormat::kBgr24: return "bgr24";
    case PixelFormat::kGray8: return "gray8";
    case PixelFormat::kYuyv: return "yuyv";
    case PixelFormat::kI420: return "i420";
    case PixelFormat::kNv12: return "nv12";
    case PixelFormat::kMjpeg: return "mjpeg";
  }
  return "?";
}

Result<PixelFormat> parse_pixel_format(std::string_view name) {
  constexpr PixelFormat kAll[] = {PixelFormat::kBgr24, PixelFormat::kGray8, PixelFormat::kYuyv,
                                  PixelFormat::kI420,  PixelFormat::kNv12,  PixelFormat::kMjpeg};
  for (auto f : kAll) {
    if (name == to_string(f)) return f;
  }
  if (name == "yuv420" || name == "yu12") return PixelFormat::kI420;
  if (name == "yuyv422" || name == "yuy2") return PixelFormat::kYuyv;
  if (name == "mjpg" || name == "jpeg") return PixelFormat::kMjpeg;
  std::string names;
  for (auto f : kAll) names += std::string(names.empty() ? "" : ", ") + to_string(f);
  return make_error(Errc::kInvalidArgument,
                    "'" + std::string(name) + "' is not a pixel format: use one of " + names);
}

std::uint32_t to_fourcc(PixelFormat format) {
  switch (format) {
    case PixelFormat::kBgr24: return V4L2_PIX_FMT_BGR24;
    case PixelFormat::kGray8: return V4L2_PIX_FMT_GREY;
    case PixelFormat::kYuyv: return V4L2_PIX_FMT_YUYV;
    case PixelFormat::kI420: return V4L2_PIX_FMT_YUV420;
    case PixelFormat::kNv12: return V4L2_PIX_FMT_NV12;
    case PixelFormat::kMjpeg: return V4L2_PIX_FMT_MJPEG;
  }
  return 0;
}

std::optional<PixelFormat> from_fourcc(std::uint32_t fourcc) {
  switch (fourcc) {
    case V4L2_PIX_FMT_BGR24: return PixelFormat::kBgr24;
    case V4L2_PIX_FMT_GREY: return PixelFormat::kGray8;
    case V4L2_PIX_FMT_YUYV: return PixelFormat::kYuyv;
    case V4L2_PIX_FMT_YUV420: return PixelFormat::kI420;
    case V4L2_PIX_FMT_NV12: return PixelFormat::kNv12;
    case V4L2_PIX_FMT_MJPEG:
    case V4L2_PIX_FMT_JPEG: return PixelFormat::kMjpeg;
    default: return std::nullopt;
  }
}

std::string fourcc_string(std::uint32_t fourcc) {
  std::string s(4, ' ');
  for (int i = 0; i < 4; ++i) {
    const char c = static_cast<char>((fourcc >> (8 * i)) & 0xff);
    s[i] = (c >= 32 && c < 127) ? c : '?';
  }
  return s;
}

std::size_t frame_bytes(PixelFormat format, int width, int height) {
  const auto w = static_cast<std::size_t>(width), h = static_cast<std::size_t>(height);
  switch (format) {
    case PixelFormat::kBgr24: return w * h * 3;
    case PixelFormat::kGray8: return w * h;
    case PixelFormat::kYuyv: return w * h * 2;
    case PixelFormat::kI420:
    case PixelFormat::kNv12: return w * h + 2 * ((w + 1) / 2) * ((h + 1) / 2);
    case PixelFormat::kMjpeg: return 0;
  }
  return 0;
}

void bgr_to_i420(const cv::Mat& bgr, std::span<std::uint8_t> out) {
  CV_Assert(bgr.type() == CV_8UC3 && bgr.cols % 2 == 0 && bgr.rows % 2 == 0);
  CV_Assert(out.size() >= frame_bytes(PixelFormat::kI420, bgr.cols, bgr.rows));
  // OpenCV writes straight into our buffer: a Mat header over it, no copy.
  cv::Mat dst(bgr.rows * 3 / 2, bgr.cols, CV_8UC1, out.data());
  cv::cvtColor(bgr, dst, cv::COLOR_BGR2YUV_I420);
}

void bgr_to_yuyv(const cv::Mat& bgr, std::span<std::uint8_t> out, cv::Mat& scratch) {
  CV_Assert(bgr.type() == CV_8UC3 && bgr.cols % 2 == 0);
  const int w = bgr.cols, h = bgr.rows;
  CV_Assert(out.size() >= frame_bytes(PixelFormat::kYuyv, w, h));
  // OpenCV 4.6 has no BGR->YUYV; convert to I420 (fast, SIMD) and interleave. Odd heights
  // are handled by converting a copy padded to an even height.
  const int he = h + (h & 1);
  scratch.create(he * 3 / 2, w, CV_8UC1);
  if (he == h) {
    cv::cvtColor(bgr, scratch, cv::COLOR_BGR2YUV_I420);
  } else {
    cv::Mat padded;
    cv::copyMakeBorder(bgr, padded, 0, 1, 0, 0, cv::BORDER_REPLICATE);
    cv::cvtColor(padded, scratch, cv::COLOR_BGR2YUV_I420);
  }
  const std::uint8_t* y_plane = scratch.ptr<std::uint8_t>(0);
  const std::uint8_t* u_plane = y_plane + static_cast<std::size_t>(w) * he;
  const std::uint8_t* v_plane = u_plane + static_cast<std::size_t>(w / 2) * (he / 2);
  std::uint8_t* dst = out.data();
  for (int row = 0; row < h; ++row) {
    const std::uint8_t* y = y_plane + static_cast<std::size_t>(row) * w;
    const std::uint8_t* u = u_plane + static_cast<std::size_t>(row / 2) * (w / 2);
    const std::uint8_t* v = v_plane + static_cast<std::size_t>(row / 2) * (w / 2);
    std::uint8_t* d = dst + static_cast<std::size_t>(row) * w * 2;
    for (int x = 0; x < w / 2; ++x) {
      d[4 * x + 0] = y[2 * x];
      d[4 * x + 1] = u[x];
      d[4 * x + 2] = y[2 * x + 1];
      d[4 * x + 3] = v[x];
    }
  }
}

bool raw_to_bgr(PixelFormat format, std::span<const std::uint8_t> data, int width, int height,
                cv::Mat& bgr) {
  const std::size_t need = frame_bytes(format, width, height);
  if (need == 0 || data.size() < need) return false;
  bgr.create(height, width, CV_8UC3);
  auto* p = const_cast<std::uint8_t*>(data.data());  // cv::Mat header only; never written
  switch (format) {
    case PixelFormat::kBgr24: cv::Mat(height, width, CV_8UC3, p).copyTo(bgr); return true;
    case PixelFormat::kGray8: cv::cvtColor(cv::Mat(height, width, CV_8UC1, p), bgr, cv::COLOR_GRAY2BGR); return true;
    case PixelFormat::kYuyv: cv::cvtColor(cv::Mat(height, width, CV_8UC2, p), bgr, cv::COLOR_YUV2BGR_YUYV); return true;
    case PixelFormat::kI420: cv::cvtColor(cv::Mat(height * 3 / 2, width, CV_8UC1, p), bgr, cv::COLOR_YUV2BGR_I420); return true;
    case PixelFormat::kNv12: cv::cvtColor(cv::Mat(height * 3 / 2, width, CV_8UC1, p), bgr, cv::COLOR_YUV2BGR_NV12); return true;
    case PixelFormat::kMjpeg: return false;
  }
  return false;
}

}  // namespace guise
