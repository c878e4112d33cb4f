#include "io/v4l2_sink.hpp"

#include <linux/videodev2.h>
#include <poll.h>

#include <cerrno>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "core/pixel_format.hpp"
#include "io/devices.hpp"
#include "io/v4l2_device.hpp"

namespace guise::io {
namespace {

constexpr const char* kDefaultLabel = "guise";
constexpr int kWritePollMs = 1000;  // v4l2loopback never blocks long; more means it is stuck

std::string loopback_hint() {
  return "load a virtual camera with `sudo modprobe v4l2loopback exclusive_caps=1 "
         "card_label=guise` (config/v4l2loopback-guise.conf and config/modules-load-guise.conf "
         "make it permanent; see docs/devices.md)";
}

std::string list_loopbacks() {
  std::string list;
  for (const auto& d : v4l2::scan_devices()) {
    if (!d.loopback()) continue;
    if (!list.empty()) list += ", ";
    list += fmt::format("{} ('{}')", d.path, d.card);
  }
  return list.empty() ? "there is no v4l2loopback device" : "loopback devices here: " + list;
}

}  // namespace

Result<void> validate_output_format(const OutputFormat& f) {
  if (f.pixel_format != PixelFormat::kYuyv && f.pixel_format != PixelFormat::kI420) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("output format {} is not supported for a v4l2loopback "
                                  "device; use yuyv (what video-call apps accept best) or i420",
                                  to_string(f.pixel_format)));
  }
  if (f.width <= 0 || f.height <= 0 || f.width % 2 != 0 || f.height % 2 != 0) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("output size {}x{} is not usable: width and height must be "
                                  "positive and even (e.g. 1280x720)",
                                  f.width, f.height));
  }
  if (f.fps <= 0) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("output fps {} must be positive (e.g. 30)", f.fps));
  }
  return {};
}

Result<std::unique_ptr<V4l2Sink>> V4l2Sink::open(const std::string& target,
                                                 const OutputFormat& format) {
  if (auto v = validate_output_format(format); !v) return v.error();
  std::string path = target;
  if (path.empty() || path.front() != '/') {
    const std::string label = path.empty() ? kDefaultLabel : path;
    auto found = find_loopback_device(label);
    if (!found) {
      return make_error(Errc::kNotFound,
                        fmt::format("no v4l2loopback device labelled '{}' ({}); {}", label,
                                    list_loopbacks(), loopback_hint()));
    }
    path = *found;
  }
  auto fd = v4l2::open_node(path);
  if (!fd) {
    if (fd.error().code == Errc::kNotFound) {
      return make_error(Errc::kNotFound, fmt::format("'{}' does not exist ({}); {}", path,
                                                     list_loopbacks(), loopback_hint()));
    }
    if (fd.error().code == Errc::kUnsupported) {
      return make_error(Errc::kUnsupported,
                        fmt::format("'{}' is not a v4l2loopback device (not a V4L2 device at "
                                    "all); {}",
                                    path, loopback_hint()));
    }
    return fd.error();
  }
  v4l2_capability cap{};
  if (v4l2::xioctl(fd->get(), VIDIOC_QUERYCAP, &cap) != 0) {
    return make_error(Errc::kUnsupported,
                      fmt::format("'{}' is not a v4l2loopback device (not a V4L2 device: {}); {}",
                                  path, v4l2::errno_string(errno), loopback_hint()));
  }
  auto caps = v4l2::query_caps(fd->get(), path);
  if (!caps) return caps.error();
  if (!caps->loopback()) {
    return make_error(Errc::kUnsupported,
                      fmt::format("'{}' ({}, driver {}) is not a v4l2loopback device: guise "
                                  "writes only to a virtual camera; {}",
                                  path, caps->card, caps->driver, loopback_hint()));
  }
  if (!caps->output()) {
    return make_error(Errc::kBusy,
                      fmt::format("'{}' ({}) is a v4l2loopback device that another program is "
                                  "already feeding (it offers only capture now); stop that "
                                  "program (another guised? ffmpeg?) or use another device. If "
                                  "nothing feeds it, a producer that wrote without streaming "
                                  "left it so (v4l2loopback 0.12): reload the module "
                                  "(sudo modprobe -r v4l2loopback; sudo modprobe v4l2loopback "
                                  "exclusive_caps=1 card_label=guise)",
                                  path, caps->card));
  }

  v4l2_format f{};
  f.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
  auto& pix = f.fmt.pix;
  pix.width = static_cast<std::uint32_t>(format.width);
  pix.height = static_cast<std::uint32_t>(format.height);
  pix.pixelformat = to_fourcc(format.pixel_format);
  pix.field = V4L2_FIELD_NONE;
  pix.bytesperline = static_cast<std::uint32_t>(
      format.pixel_format == PixelFormat::kYuyv ? format.width * 2 : format.width);
  pix.sizeimage =
      static_cast<std::uint32_t>(frame_bytes(format.pixel_format, format.width, format.height));
  pix.colorspace = V4L2_COLORSPACE_SMPTE170M;  // BT.601, what bgr_to_yuyv/i420 write
  if (v4l2::xioctl(fd->get(), VIDIOC_S_FMT, &f) != 0) {
    const int err = errno;
    if (err == EBUSY) {
      return make_error(Errc::kBusy, fmt::format("'{}' ({}): the format is held by another "
                                                 "program; stop it and try again",
                                                 path, caps->card));
    }
    return make_error(Errc::kIo, fmt::format("'{}' ({}): VIDIOC_S_FMT {} {}x{} failed: {}", path,
                                             caps->card, to_string(format.pixel_format),
                                             format.width, format.height, v4l2::errno_string(err)));
  }
  if (pix.width != static_cast<std::uint32_t>(format.width) ||
      pix.height != static_cast<std::uint32_t>(format.height) ||
      pix.pixelformat != to_fourcc(format.pixel_format)) {
    return make_error(Errc::kUnsupported,
                      fmt::format("'{}' ({}) keeps format {} {}x{} instead of {} {}x{} (a reader "
                                  "or the module's max_width/max_height fix it); stop readers or "
                                  "reload v4l2loopback",
                                  path, caps->card, fourcc_string(pix.pixelformat), pix.width,
                                  pix.height, to_string(format.pixel_format), format.width,
                                  format.height));
  }
  v4l2_streamparm parm{};
  parm.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
  parm.parm.output.timeperframe = {1, static_cast<std::uint32_t>(format.fps)};
  if (v4l2::xioctl(fd->get(), VIDIOC_S_PARM, &parm) != 0) {
    spdlog::debug("{}: VIDIOC_S_PARM {} fps: {}", path, format.fps, v4l2::errno_string(errno));
  }

  // v4l2loopback 0.12 counts an opener as the producer only after STREAMON on the output
  // queue; one that just write()s leaves the device stuck in capture-only mode when it
  // closes, and a restarted guised could not open it again. STREAMON also makes the device
  // a camera right away, before the first frame.
  int type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
  if (v4l2::xioctl(fd->get(), VIDIOC_STREAMON, &type) != 0) {
    spdlog::debug("{}: VIDIOC_STREAMON (output): {}", path, v4l2::errno_string(errno));
  }

  std::unique_ptr<V4l2Sink> sink(new V4l2Sink());
  sink->fd_ = std::move(*fd);
  sink->format_ = format;
  sink->path_ = path;
  sink->out_.resize(frame_bytes(format.pixel_format, format.width, format.height));
  sink->description_ = fmt::format("v4l2:{} ({}) {}x{} {} {} fps", path, caps->card, format.width,
                                   format.height, to_string(format.pixel_format), format.fps);
  return sink;
}

Result<void> V4l2Sink::write(const RenderedFrame& frame) {
  if (!frame) return make_error(Errc::kInternal, fmt::format("{}: empty frame", path_));
  const cv::Mat& bgr = frame.pixels();
  if (bgr.cols != format_.width || bgr.rows != format_.height || bgr.type() != CV_8UC3) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("{}: frame is {}x{} (type {}), the sink was opened for {}x{} "
                                  "BGR",
                                  path_, bgr.cols, bgr.rows, bgr.type(), format_.width,
                                  format_.height));
  }
  if (format_.pixel_format == PixelFormat::kYuyv) {
    // The renderer's own conversion, when it attached one (only the changed part of the
    // frame was converted).
    if (const cv::Mat* y = frame.yuyv(); y != nullptr && y->rows == bgr.rows &&
                                          y->cols == bgr.cols && y->type() == CV_8UC2 &&
                                          y->isContinuous()) {
      return write_all(y->data, y->total() * y->elemSize());
    }
    bgr_to_yuyv(bgr, out_, scratch_);
  } else {
    bgr_to_i420(bgr, out_);
  }
  return write_all(out_.data(), out_.size());
}

Result<void> V4l2Sink::write_all(const std::uint8_t* data, std::size_t size) {
  std::size_t done = 0;
  while (done < size) {
    const ssize_t n = ::write(fd_.get(), data + done, size - done);
    if (n > 0) {
      done += static_cast<std::size_t>(n);
      continue;
    }
    const int err = n == 0 ? EIO : errno;
    if (err == EINTR) continue;
    if (err == EAGAIN) {
      pollfd p{fd_.get(), POLLOUT, 0};
      const int r = ::poll(&p, 1, kWritePollMs);
      if (r == 0) {
        return make_error(Errc::kTimeout,
                          fmt::format("{}: device accepted no data for {} ms", path_,
                                      kWritePollMs));
      }
      continue;
    }
    if (err == ENODEV) {
      return make_error(Errc::kDeviceLost,
                        fmt::format("{}: the v4l2loopback device went away (module unloaded?)",
                                    path_));
    }
    return make_error(Errc::kIo, fmt::format("{}: write failed after {} of {} bytes: {}", path_,
                                             done, size, v4l2::errno_string(err)));
  }
  return {};
}

Result<std::unique_ptr<Sink>> open_v4l2_sink(const Spec& spec, const OutputFormat& format) {
  auto sink = V4l2Sink::open(spec.target, format);
  if (!sink) return sink.error();
  return std::unique_ptr<Sink>(std::move(*sink));
}

}  // namespace guise::io
