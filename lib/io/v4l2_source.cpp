#include "io/v4l2_source.hpp"

#include <linux/videodev2.h>
#include <poll.h>
#include <sys/eventfd.h>

#include <algorithm>
#include <cerrno>
#include <climits>
#include <cmath>
#include <cstring>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "io/v4l2_device.hpp"
#include "io/v4l2_negotiate.hpp"

namespace guise::io {
namespace {

constexpr std::uint32_t kDriverBuffers = 4;
constexpr std::size_t kPoolFrames = 4;
// A driver timestamp copied from a producer (v4l2loopback) is trusted only this close to
// our own monotonic clock; otherwise it may come from another clock.
constexpr TimestampNs kCopiedTimestampWindowNs = 5'000'000'000;

bool is_unplug(int err) { return err == ENODEV || err == EIO || err == ENXIO; }

Result<std::string> resolve_target(const std::string& target) {
  if (target.empty()) {
    if (auto cam = find_camera_device()) return *cam;
    return make_error(Errc::kNotFound,
                      "no camera given and none found: " + v4l2::describe_cameras() +
                          "; set --source v4l2:/dev/videoN (config key source)");
  }
  if (target.front() == '/') return target;
  if (auto path = v4l2::find_by_card(v4l2::scan_devices(), target)) return *path;
  return make_error(Errc::kNotFound,
                    fmt::format("no V4L2 device named '{}'; {}; give v4l2:/dev/videoN or one of "
                                "these names",
                                target, v4l2::describe_cameras()));
}

std::string fps_text(double fps) { return fmt::format("{:g}", std::round(fps * 100) / 100); }

}  // namespace

V4l2Source::V4l2Source(std::string target, const CaptureRequest& request)
    : target_(std::move(target)),
      request_(request),
      wake_(::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC)) {}

V4l2Source::~V4l2Source() { stop(); }

Result<std::unique_ptr<V4l2Source>> V4l2Source::open(const std::string& target,
                                                     const CaptureRequest& request) {
  auto path = resolve_target(target);
  if (!path) return path.error();
  std::unique_ptr<V4l2Source> source(new V4l2Source(target, request));
  if (!source->wake_) {
    return make_error(Errc::kInternal, fmt::format("eventfd: {}", v4l2::errno_string(errno)));
  }
  if (auto r = source->start(*path); !r) return r.error();
  return source;
}

Result<void> V4l2Source::start(const std::string& path) {
  auto fd = v4l2::open_node(path);
  if (!fd) return fd.error();
  auto caps = v4l2::query_caps(fd->get(), path);
  if (!caps) return caps.error();
  if (caps->loopback() && !caps->capture()) {
    return make_error(
        Errc::kUnsupported,
        fmt::format("'{}' ({}) is a v4l2loopback device that offers only video output right "
                    "now: with exclusive_caps=1 it becomes a camera only while a program writes "
                    "to it (is it guise's own output?). Start its producer first, or pick the "
                    "real camera; {}",
                    path, caps->card, v4l2::describe_cameras()));
  }
  if (caps->capture_mplane()) {
    return make_error(Errc::kUnsupported,
                      fmt::format("'{}' ({}) offers only multi-planar capture, which guise does "
                                  "not read; try --source libcamera:",
                                  path, caps->card));
  }
  if (!caps->capture()) {
    return make_error(Errc::kUnsupported,
                      fmt::format("'{}' ({}, driver {}) is not a video capture device; {}", path,
                                  caps->card, caps->driver, v4l2::describe_cameras()));
  }
  if (!caps->streaming()) {
    return make_error(Errc::kUnsupported,
                      fmt::format("'{}' ({}) does not support streaming I/O, which guise needs",
                                  path, caps->card));
  }

  const auto modes = v4l2::enumerate_modes(fd->get(), request_);
  const auto nego = negotiate_capture(modes, request_);
  if (nego.status == NegotiationStatus::kInvalid) {
    return make_error(Errc::kUnsupported,
                      fmt::format("'{}' ({}): {}", path, caps->card, nego.reason));
  }
  if (nego.status == NegotiationStatus::kAdjusted) {
    spdlog::warn("{} ({}): {}", path, caps->card, nego.reason);
  }

  const auto busy = [&](const char* what) {
    return make_error(Errc::kBusy,
                      fmt::format("'{}' ({}) is busy ({}): another program is using the camera; "
                                  "close it (fuser -v {} shows which) and try again",
                                  path, caps->card, what, path));
  };
  const auto failed = [&](const char* what, int err) {
    if (err == EBUSY) return busy(what);
    return make_error(Errc::kIo, fmt::format("'{}' ({}): {} failed: {}", path, caps->card, what,
                                             v4l2::errno_string(err)));
  };

  v4l2_format f{};
  f.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  f.fmt.pix.width = static_cast<std::uint32_t>(nego.mode.width);
  f.fmt.pix.height = static_cast<std::uint32_t>(nego.mode.height);
  f.fmt.pix.pixelformat = nego.mode.fourcc;
  f.fmt.pix.field = V4L2_FIELD_NONE;
  if (v4l2::xioctl(fd->get(), VIDIOC_S_FMT, &f) != 0) return failed("VIDIOC_S_FMT", errno);
  // The driver has the last word on the format.
  const auto got = from_fourcc(f.fmt.pix.pixelformat);
  if (!got || !capture_decodable(*got)) {
    return make_error(Errc::kUnsupported,
                      fmt::format("'{}' ({}) switched to format {}, which guise cannot decode",
                                  path, caps->card, fourcc_string(f.fmt.pix.pixelformat)));
  }
  const int width = static_cast<int>(f.fmt.pix.width), height = static_cast<int>(f.fmt.pix.height);
  if (width <= 0 || height <= 0 || (*got != PixelFormat::kMjpeg && (width % 2 || height % 2))) {
    return make_error(Errc::kUnsupported, fmt::format("'{}' ({}): unusable frame size {}x{}", path,
                                                      caps->card, width, height));
  }

  v4l2_streamparm parm{};
  parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  parm.parm.capture.timeperframe.numerator = 1000;
  parm.parm.capture.timeperframe.denominator =
      static_cast<std::uint32_t>(std::lround(nego.mode.fps * 1000));
  double fps = nego.mode.fps;
  // Not every driver lets the reader set the rate (v4l2loopback follows its producer).
  if (v4l2::xioctl(fd->get(), VIDIOC_S_PARM, &parm) == 0 ||
      v4l2::xioctl(fd->get(), VIDIOC_G_PARM, &parm) == 0) {
    const auto& tpf = parm.parm.capture.timeperframe;
    if (tpf.numerator > 0 && tpf.denominator > 0) fps = double(tpf.denominator) / tpf.numerator;
  }

  v4l2_requestbuffers req{};
  req.count = kDriverBuffers;
  req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  req.memory = V4L2_MEMORY_MMAP;
  if (v4l2::xioctl(fd->get(), VIDIOC_REQBUFS, &req) != 0) return failed("VIDIOC_REQBUFS", errno);
  if (req.count < 2) {
    return make_error(Errc::kIo, fmt::format("'{}' ({}): the driver gave {} buffer(s), need 2",
                                             path, caps->card, req.count));
  }
  std::vector<MappedRegion> buffers;
  for (std::uint32_t i = 0; i < req.count; ++i) {
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = i;
    if (v4l2::xioctl(fd->get(), VIDIOC_QUERYBUF, &b) != 0) return failed("VIDIOC_QUERYBUF", errno);
    MappedRegion region(fd->get(), b.length, static_cast<off_t>(b.m.offset), PROT_READ);
    if (!region.valid()) return failed("mmap", errno);
    buffers.push_back(std::move(region));
    if (v4l2::xioctl(fd->get(), VIDIOC_QBUF, &b) != 0) return failed("VIDIOC_QBUF", errno);
  }
  int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (v4l2::xioctl(fd->get(), VIDIOC_STREAMON, &type) != 0) return failed("VIDIOC_STREAMON", errno);

  fd_ = std::move(*fd);
  buffers_ = std::move(buffers);
  streaming_ = true;
  lost_ = false;
  format_ = *got;
  fps_ = fps;
  bytesperline_ = f.fmt.pix.bytesperline;
  card_ = caps->card;
  bus_info_ = caps->bus_info;
  if (caps->loopback() && !caps->output()) exclusive_loopback_ = true;
  if (!pool_ || pool_->width() != width || pool_->height() != height) {
    if (pool_) retired_pools_.push_back(std::move(pool_));
    pool_ = std::make_unique<BufferPool>(width, height, CV_8UC3, kPoolFrames);
  }
  std::erase_if(retired_pools_, [](const auto& p) { return p->available() == p->capacity(); });
  width_ = width;
  height_ = height;
  packed_.reserve(frame_bytes(format_, width_, height_));
  {
    std::lock_guard lock(info_mutex_);
    path_ = path;
    info_.width = width;
    info_.height = height;
    info_.fps = fps;
    info_.description = fmt::format("v4l2:{} ({}) {}x{} {} {} fps", path, card_, width, height,
                                    fourcc_string(f.fmt.pix.pixelformat), fps_text(fps));
  }
  spdlog::info("camera {}", info_.description);
  return {};
}

void V4l2Source::stop() {
  if (fd_ && streaming_) {
    int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    v4l2::xioctl(fd_.get(), VIDIOC_STREAMOFF, &type);
  }
  streaming_ = false;
  buffers_.clear();  // unmap before the fd goes, so the driver can free its buffers
  fd_.reset();
}

Error V4l2Source::mark_lost(const std::string& what, int err) {
  lost_ = true;
  stop();
  return make_error(Errc::kDeviceLost,
                    fmt::format("camera '{}' ({}) was lost ({}: {}); guise retries until it is "
                                "plugged in again",
                                path(), card_, what, v4l2::errno_string(err)));
}

bool V4l2Source::requeue(std::uint32_t index) {
  v4l2_buffer b{};
  b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  b.memory = V4L2_MEMORY_MMAP;
  b.index = index;
  return v4l2::xioctl(fd_.get(), VIDIOC_QBUF, &b) == 0;
}

Result<CameraFrame> V4l2Source::read(std::chrono::milliseconds timeout) {
  if (lost_ || !streaming_) {
    return make_error(Errc::kDeviceLost,
                      fmt::format("camera '{}' ({}) is gone; waiting for reopen()", path(), card_));
  }
  pollfd fds[2] = {{fd_.get(), POLLIN, 0}, {wake_.get(), POLLIN, 0}};
  const int ms = static_cast<int>(std::clamp<long long>(timeout.count(), 0, INT_MAX));
  const int r = ::poll(fds, 2, ms);
  if (r < 0) {
    if (errno == EINTR) return make_error(Errc::kTimeout, "capture poll interrupted by a signal");
    return make_error(Errc::kIo,
                      fmt::format("poll on '{}': {}", path(), v4l2::errno_string(errno)));
  }
  if (fds[1].revents & POLLIN) {
    std::uint64_t n;
    [[maybe_unused]] auto ignored = ::read(wake_.get(), &n, sizeof n);
    return make_error(Errc::kTimeout, "capture interrupted");
  }
  if (r == 0) {
    return make_error(Errc::kTimeout, fmt::format("no frame from '{}' ({}) in {} ms", path(),
                                                  card_, timeout.count()));
  }

  // Latest frame wins: take every ready buffer, give all but the newest straight back.
  bool have = false;
  v4l2_buffer latest{};
  for (;;) {
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    if (v4l2::xioctl(fd_.get(), VIDIOC_DQBUF, &b) == 0) {
      if (have) {
        ++dropped_;
        if (!requeue(latest.index)) return mark_lost("VIDIOC_QBUF", errno);
      }
      latest = b;
      have = true;
      continue;
    }
    const int err = errno;
    if (err == EAGAIN) break;
    if (have) requeue(latest.index);
    if (is_unplug(err)) return mark_lost("VIDIOC_DQBUF", err);
    return make_error(Errc::kIo, fmt::format("VIDIOC_DQBUF on '{}': {}", path(),
                                             v4l2::errno_string(err)));
  }
  if (!have) {
    if (fds[0].revents & (POLLERR | POLLHUP | POLLNVAL)) return mark_lost("poll", ENODEV);
    return make_error(Errc::kTimeout, fmt::format("no frame from '{}' ({})", path(), card_));
  }
  if (latest.index >= buffers_.size()) {
    return make_error(Errc::kInternal, fmt::format("'{}': driver returned buffer {} of {}", path(),
                                                   latest.index, buffers_.size()));
  }
  if (latest.flags & V4L2_BUF_FLAG_ERROR) {
    requeue(latest.index);
    return make_error(Errc::kCorrupt,
                      fmt::format("'{}': the driver flagged frame {} as damaged", path(),
                                  latest.sequence));
  }

  TimestampNs ts = static_cast<TimestampNs>(latest.timestamp.tv_sec) * 1'000'000'000 +
                   static_cast<TimestampNs>(latest.timestamp.tv_usec) * 1000;
  const auto ts_kind = latest.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK;
  const TimestampNs now = monotonic_now_ns();
  if (ts == 0 || (ts_kind != V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC &&
                  std::llabs(now - ts) > kCopiedTimestampWindowNs)) {
    ts = now;
  }
  auto frame = deliver(latest.index, latest.bytesused, ts);
  if (!requeue(latest.index)) {
    const int err = errno;
    if (is_unplug(err)) return mark_lost("VIDIOC_QBUF", err);
  }
  return frame;
}

std::span<const std::uint8_t> V4l2Source::packed(std::span<const std::uint8_t> data) {
  const std::size_t row = format_ == PixelFormat::kYuyv ? std::size_t(width_) * 2 : width_;
  if (format_ == PixelFormat::kMjpeg || bytesperline_ == 0 || bytesperline_ == row) return data;
  // Padded rows: copy into a packed buffer (sized once per format).
  if (format_ == PixelFormat::kI420) return data;  // planar strides: assume packed (loopback)
  const std::size_t rows = format_ == PixelFormat::kYuyv ? height_ : height_ + height_ / 2;
  if (data.size() < bytesperline_ * (rows - 1) + row) return {};
  packed_.resize(row * rows);
  for (std::size_t y = 0; y < rows; ++y) {
    std::memcpy(packed_.data() + y * row, data.data() + y * bytesperline_, row);
  }
  return packed_;
}

Result<CameraFrame> V4l2Source::deliver(std::uint32_t index, std::uint32_t bytesused,
                                        TimestampNs ts) {
  const MappedRegion& region = buffers_[index];
  const std::size_t used =
      bytesused ? std::min<std::size_t>(bytesused, region.size()) : region.size();
  std::span<const std::uint8_t> data(region.data(), used);
  auto buffer = pool_->acquire();
  if (!buffer) {
    ++dropped_;
    return make_error(Errc::kBusy, fmt::format("'{}': all {} frame buffers are held by consumers; "
                                               "frame dropped",
                                               path(), pool_->capacity()));
  }
  CameraFrame frame(std::move(*buffer), sequence_, ts);
  cv::Mat& bgr = frame.mutable_pixels(CaptureAccess::key());
  if (format_ == PixelFormat::kMjpeg) {
    // A JPEG of another size would make the decoder reallocate the pooled image.
    auto size = decoder_.peek_size(data);
    if (!size) {
      return make_error(Errc::kCorrupt, fmt::format("'{}': {}", path(), size.error().message));
    }
    if (size->width != width_ || size->height != height_) {
      return make_error(Errc::kCorrupt, fmt::format("'{}': MJPEG frame is {}x{}, expected {}x{}",
                                                    path(), size->width, size->height, width_,
                                                    height_));
    }
    if (auto r = decoder_.decode(data, bgr); !r) {
      return make_error(Errc::kCorrupt, fmt::format("'{}': {}", path(), r.error().message));
    }
  } else {
    const auto pixels = packed(data);
    if (pixels.empty() || !raw_to_bgr(format_, pixels, width_, height_, bgr)) {
      return make_error(Errc::kCorrupt,
                        fmt::format("'{}': short {} frame ({} bytes, {}x{} needs {})", path(),
                                    to_string(format_), used, width_, height_,
                                    frame_bytes(format_, width_, height_)));
    }
  }
  ++sequence_;
  return frame;
}

Result<std::string> V4l2Source::resolve_for_reopen() const {
  auto devices = v4l2::scan_devices();
  const std::string old = path();
  bool stale = false;
  if (exclusive_loopback_) {
    // After a stall the producer may be gone and a new one waiting to set another size,
    // which it can do only once nobody holds the node: don't take the old format back.
    stale = std::any_of(devices.begin(), devices.end(), [&](const v4l2::DeviceCaps& d) {
      return d.path == old && d.loopback_without_producer();
    });
    devices = v4l2::without_stale_loopbacks(devices);
  }
  if (!target_.empty() && target_.front() != '/') {
    if (auto p = v4l2::find_by_card(devices, target_)) return *p;
  } else if (auto p = v4l2::pick_reopen_device(devices, card_, bus_info_, old)) {
    return *p;
  }
  if (stale) {
    return make_error(Errc::kNotFound,
                      fmt::format("camera '{}' ({}) is a v4l2loopback device whose producer has "
                                  "gone: it keeps the old format with nobody writing; waiting "
                                  "for a program to stream to it again",
                                  card_, old));
  }
  return make_error(Errc::kNotFound,
                    fmt::format("camera '{}' (was {}) is not back yet; {}", card_, old,
                                v4l2::describe_cameras()));
}

Result<void> V4l2Source::reopen() {
  if (!lost_ && streaming_) return {};
  stop();
  auto path = resolve_for_reopen();
  if (!path) return path.error();
  if (auto r = start(*path); !r) return r;
  return {};
}

Result<void> V4l2Source::restart() {
  lost_ = true;  // release the device first, then find it again (perhaps at a new size)
  return reopen();
}

SourceInfo V4l2Source::info() const {
  std::lock_guard lock(info_mutex_);
  return info_;
}

std::string V4l2Source::path() const {
  std::lock_guard lock(info_mutex_);
  return path_;
}

void V4l2Source::interrupt() {
  const std::uint64_t one = 1;
  [[maybe_unused]] auto ignored = ::write(wake_.get(), &one, sizeof one);
}

Result<std::unique_ptr<Source>> open_v4l2_source(const Spec& spec, const CaptureRequest& request) {
  auto source = V4l2Source::open(spec.target, request);
  if (!source) return source.error();
  return std::unique_ptr<Source>(std::move(*source));
}

std::optional<std::string> find_camera_device() {
  for (const auto& d : v4l2::scan_devices()) {
    if (d.capture() && !d.loopback()) return d.path;
  }
  return std::nullopt;
}

std::optional<std::string> find_loopback_device(std::string_view label) {
  const auto devices = v4l2::scan_devices();
  for (const auto& d : devices) {
    if (d.loopback() && d.card == label) return d.path;
  }
  std::vector<v4l2::DeviceCaps> loopbacks;
  for (const auto& d : devices) {
    if (d.loopback()) loopbacks.push_back(d);
  }
  // Case-insensitive too, but not a substring: "guise" must not pick "guise-test".
  for (const auto& d : loopbacks) {
    if (d.card.size() == label.size() &&
        std::equal(d.card.begin(), d.card.end(), label.begin(), [](char a, char b) {
          return std::tolower(static_cast<unsigned char>(a)) ==
                 std::tolower(static_cast<unsigned char>(b));
        })) {
      return d.path;
    }
  }
  return std::nullopt;
}

}  // namespace guise::io
