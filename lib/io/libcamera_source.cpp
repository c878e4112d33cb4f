#include "io/libcamera_source.hpp"

#include "io/devices.hpp"

#ifdef GUISE_HAVE_LIBCAMERA

#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <condition_variable>
#include <cstdlib>
#include <cstring>
#include <map>
#include <mutex>

#include <fmt/format.h>
#include <libcamera/libcamera.h>
#include <spdlog/spdlog.h>

#include "core/frame.hpp"
#include "core/mjpeg_decoder.hpp"
#include "core/pixel_format.hpp"
#include "io/fd.hpp"

namespace guise::io {
namespace {

namespace lc = libcamera;

constexpr unsigned kBufferCount = 4;
constexpr std::size_t kPoolFrames = 4;
constexpr TimestampNs kTimestampWindowNs = 5'000'000'000;

std::string errstr(int negative_errno) { return std::strerror(-negative_errno); }

// libcamera allows one CameraManager per process; sources and listings share it and it
// stops when the last user lets go.
std::shared_ptr<lc::CameraManager> shared_manager(std::string* error) {
  static std::mutex mutex;
  static std::weak_ptr<lc::CameraManager> weak;
  std::lock_guard lock(mutex);
  if (auto m = weak.lock()) return m;
  // libcamera reads its log levels once, when its logger starts; keep its INFO chatter
  // (and "No IPA found" for plain UVC cameras) off guise's stderr unless asked for.
  ::setenv("LIBCAMERA_LOG_LEVELS", "*:ERROR", /*overwrite=*/0);
  std::shared_ptr<lc::CameraManager> m(new lc::CameraManager, [](lc::CameraManager* c) {
    c->stop();
    delete c;
  });
  if (int r = m->start(); r != 0) {
    *error = fmt::format("libcamera: cannot start the camera manager: {}", errstr(r));
    return nullptr;
  }
  weak = m;
  return m;
}

std::optional<PixelFormat> to_guise(const lc::PixelFormat& f) {
  if (f == lc::formats::YUYV) return PixelFormat::kYuyv;
  if (f == lc::formats::NV12) return PixelFormat::kNv12;
  if (f == lc::formats::MJPEG) return PixelFormat::kMjpeg;
  return std::nullopt;
}

lc::PixelFormat to_libcamera(PixelFormat f) {
  switch (f) {
    case PixelFormat::kYuyv: return lc::formats::YUYV;
    case PixelFormat::kNv12: return lc::formats::NV12;
    case PixelFormat::kMjpeg: return lc::formats::MJPEG;
    default: return {};
  }
}

std::string camera_list(const lc::CameraManager& m) {
  std::string out;
  for (const auto& c : m.cameras()) {
    if (!out.empty()) out += ", ";
    out += "'" + c->id() + "'";
  }
  return out.empty() ? "libcamera finds no camera" : "libcamera cameras: " + out;
}

class LibcameraSource final : public Source {
 public:
  LibcameraSource(std::shared_ptr<lc::CameraManager> manager, std::string id,
                  const CaptureRequest& request)
      : manager_(std::move(manager)), id_(std::move(id)), request_(request) {}
  ~LibcameraSource() override { stop(); }

  Result<void> start();
  Result<CameraFrame> read(std::chrono::milliseconds timeout) override;
  Result<void> reopen() override;
  /// \brief A camera that stalled while still there: let it go and start it again.
  /// (reopen() keeps a camera that is not lost, so it cannot stand in for this.)
  Result<void> restart() override {
    stop();
    return start();
  }
  SourceInfo info() const override {
    std::lock_guard lock(mutex_);
    return info_;
  }
  void interrupt() override {
    std::lock_guard lock(mutex_);
    interrupted_ = true;
    cv_.notify_all();
  }

 private:
  void stop();
  void on_request_completed(lc::Request* request);
  void on_disconnected();
  void requeue(lc::Request* request);  // mutex_ held
  Result<void> map_buffers();
  Result<CameraFrame> convert(const lc::FrameBuffer& buffer);

  struct Mapping {
    std::vector<std::span<const std::uint8_t>> planes;
  };

  std::shared_ptr<lc::CameraManager> manager_;  // outlives camera_
  std::string id_;
  CaptureRequest request_;
  std::shared_ptr<lc::Camera> camera_;
  bool acquired_ = false;
  std::unique_ptr<lc::CameraConfiguration> config_;
  std::unique_ptr<lc::FrameBufferAllocator> allocator_;
  lc::Stream* stream_ = nullptr;
  std::vector<std::unique_ptr<lc::Request>> requests_;
  std::vector<MappedRegion> regions_;
  std::map<const lc::FrameBuffer*, Mapping> mappings_;

  mutable std::mutex mutex_;
  std::condition_variable cv_;
  lc::Request* ready_ = nullptr;  // newest completed request not yet read
  bool running_ = false;
  bool interrupted_ = false;
  bool lost_ = false;
  SourceInfo info_;

  PixelFormat format_ = PixelFormat::kYuyv;
  int width_ = 0;
  int height_ = 0;
  unsigned stride_ = 0;
  std::unique_ptr<BufferPool> pool_;
  std::vector<std::unique_ptr<BufferPool>> retired_pools_;
  MjpegDecoder decoder_;
  std::vector<std::uint8_t> packed_;
  std::uint64_t sequence_ = 0;
  std::uint64_t dropped_ = 0;
};

Result<void> LibcameraSource::start() {
  camera_ = manager_->get(id_);
  if (!camera_) {
    return make_error(Errc::kNotFound, fmt::format("libcamera camera '{}' is not there; {}", id_,
                                                   camera_list(*manager_)));
  }
  if (int r = camera_->acquire(); r != 0) {
    camera_.reset();
    if (r == -EBUSY) {
      return make_error(Errc::kBusy, fmt::format("libcamera camera '{}' is busy: another program "
                                                 "is using the camera; close it and try again",
                                                 id_));
    }
    return make_error(Errc::kIo, fmt::format("libcamera camera '{}': acquire: {}", id_, errstr(r)));
  }
  acquired_ = true;
  const auto fail = [&](Errc code, std::string msg) {
    stop();
    return make_error(code, fmt::format("libcamera camera '{}': {}", id_, msg));
  };

  config_ = camera_->generateConfiguration({lc::StreamRole::Viewfinder});
  if (!config_ || config_->empty()) return fail(Errc::kUnsupported, "no viewfinder stream");
  lc::StreamConfiguration& sc = config_->at(0);
  const auto offered = sc.formats().pixelformats();
  std::vector<PixelFormat> wanted;
  if (request_.format) {
    wanted.push_back(*request_.format);
  } else {
    wanted = {PixelFormat::kYuyv, PixelFormat::kMjpeg, PixelFormat::kNv12};
  }
  std::optional<lc::PixelFormat> chosen;
  for (auto w : wanted) {
    const auto f = to_libcamera(w);
    if (f.isValid() && std::find(offered.begin(), offered.end(), f) != offered.end()) {
      chosen = f;
      break;
    }
  }
  if (!chosen) {
    std::string list;
    for (const auto& f : offered) list += (list.empty() ? "" : ", ") + f.toString();
    return fail(Errc::kUnsupported,
                fmt::format("offers {} for a viewfinder; guise reads {}", list,
                            request_.format ? to_string(*request_.format) : "yuyv, mjpeg or nv12"));
  }
  sc.pixelFormat = *chosen;
  sc.size = lc::Size(static_cast<unsigned>(request_.width), static_cast<unsigned>(request_.height));
  sc.bufferCount = kBufferCount;
  switch (config_->validate()) {
    case lc::CameraConfiguration::Invalid:
      return fail(Errc::kUnsupported, fmt::format("cannot stream {}x{} {}", request_.width,
                                                  request_.height, chosen->toString()));
    case lc::CameraConfiguration::Adjusted:
      // Adjusted also covers what guise leaves to the camera (stride, buffer count):
      // worth a warning only when the size or the format moved.
      if (sc.size.width != static_cast<unsigned>(request_.width) ||
          sc.size.height != static_cast<unsigned>(request_.height) || sc.pixelFormat != *chosen) {
        spdlog::warn("libcamera camera '{}': asked {}x{} {}, got {}", id_, request_.width,
                     request_.height, chosen->toString(), sc.toString());
      }
      break;
    case lc::CameraConfiguration::Valid: break;
  }
  const auto got = to_guise(sc.pixelFormat);
  if (!got) {
    return fail(Errc::kUnsupported, fmt::format("switched to {}, which guise cannot decode",
                                                sc.pixelFormat.toString()));
  }
  if (int r = camera_->configure(config_.get()); r != 0) {
    return fail(r == -EBUSY ? Errc::kBusy : Errc::kIo, fmt::format("configure: {}", errstr(r)));
  }
  stream_ = sc.stream();
  format_ = *got;
  width_ = static_cast<int>(sc.size.width);
  height_ = static_cast<int>(sc.size.height);
  stride_ = sc.stride;

  allocator_ = std::make_unique<lc::FrameBufferAllocator>(camera_);
  if (int r = allocator_->allocate(stream_); r < 0) {
    return fail(Errc::kIo, fmt::format("buffer allocation: {}", errstr(r)));
  }
  if (auto r = map_buffers(); !r) return fail(r.error().code, r.error().message);
  for (const auto& buffer : allocator_->buffers(stream_)) {
    auto request = camera_->createRequest();
    if (!request) return fail(Errc::kIo, "cannot create a request");
    if (int r = request->addBuffer(stream_, buffer.get()); r != 0) {
      return fail(Errc::kIo, fmt::format("addBuffer: {}", errstr(r)));
    }
    requests_.push_back(std::move(request));
  }

  if (!pool_ || pool_->width() != width_ || pool_->height() != height_) {
    if (pool_) retired_pools_.push_back(std::move(pool_));
    pool_ = std::make_unique<BufferPool>(width_, height_, CV_8UC3, kPoolFrames);
  }
  std::erase_if(retired_pools_, [](const auto& p) { return p->available() == p->capacity(); });
  packed_.reserve(frame_bytes(format_, width_, height_));

  camera_->requestCompleted.connect(this, &LibcameraSource::on_request_completed);
  camera_->disconnected.connect(this, &LibcameraSource::on_disconnected);
  lc::ControlList controls(camera_->controls());
  if (camera_->controls().count(&lc::controls::FrameDurationLimits)) {
    const auto frame_us = static_cast<std::int64_t>(std::lround(1e6 / request_.fps));
    controls.set(lc::controls::FrameDurationLimits, {frame_us, frame_us});
  }
  {
    std::lock_guard lock(mutex_);
    running_ = true;
    lost_ = false;
    ready_ = nullptr;
  }
  if (int r = camera_->start(&controls); r != 0) {
    return fail(Errc::kIo, fmt::format("start: {}", errstr(r)));
  }
  {
    std::lock_guard lock(mutex_);
    for (auto& request : requests_) {
      if (int r = camera_->queueRequest(request.get()); r != 0) {
        spdlog::warn("libcamera camera '{}': queueRequest: {}", id_, errstr(r));
      }
    }
    info_.width = width_;
    info_.height = height_;
    info_.fps = request_.fps;
    info_.description = fmt::format("libcamera:{} {}x{} {} {:g} fps", id_, width_, height_,
                                    sc.pixelFormat.toString(), request_.fps);
  }
  spdlog::info("camera {}", info_.description);
  return {};
}

Result<void> LibcameraSource::map_buffers() {
  // Planes of one buffer often share a dmabuf: map each fd once, whole.
  for (const auto& buffer : allocator_->buffers(stream_)) {
    Mapping mapping;
    std::map<int, std::size_t> region_of_fd;
    for (const auto& plane : buffer->planes()) {
      const int fd = plane.fd.get();
      auto it = region_of_fd.find(fd);
      if (it == region_of_fd.end()) {
        const off_t length = ::lseek(fd, 0, SEEK_END);
        if (length <= 0) return make_error(Errc::kIo, "cannot size a frame buffer");
        MappedRegion region(fd, static_cast<std::size_t>(length), 0, PROT_READ);
        if (!region.valid()) {
          return make_error(Errc::kIo, fmt::format("mmap: {}", std::strerror(errno)));
        }
        regions_.push_back(std::move(region));
        it = region_of_fd.emplace(fd, regions_.size() - 1).first;
      }
      const MappedRegion& r = regions_[it->second];
      if (plane.offset + plane.length > r.size()) {
        return make_error(Errc::kIo, "a frame buffer plane lies outside its buffer");
      }
      mapping.planes.emplace_back(r.data() + plane.offset, plane.length);
    }
    mappings_.emplace(buffer.get(), std::move(mapping));
  }
  return {};
}

void LibcameraSource::stop() {
  {
    std::lock_guard lock(mutex_);
    running_ = false;
    ready_ = nullptr;
  }
  if (camera_) {
    camera_->stop();  // cancels queued requests; the handler ignores them
    camera_->requestCompleted.disconnect(this);
    camera_->disconnected.disconnect(this);
  }
  requests_.clear();
  mappings_.clear();
  regions_.clear();
  if (allocator_ && stream_) allocator_->free(stream_);
  allocator_.reset();
  config_.reset();
  stream_ = nullptr;
  if (camera_ && acquired_) camera_->release();
  acquired_ = false;
  camera_.reset();
}

void LibcameraSource::requeue(lc::Request* request) {
  request->reuse(lc::Request::ReuseBuffers);
  camera_->queueRequest(request);
}

// Runs on libcamera's thread.
void LibcameraSource::on_request_completed(lc::Request* request) {
  if (request->status() == lc::Request::RequestCancelled) return;
  std::lock_guard lock(mutex_);
  if (!running_) return;
  if (ready_) {  // latest frame wins: the unread one goes straight back to the camera
    ++dropped_;
    requeue(ready_);
  }
  ready_ = request;
  cv_.notify_all();
}

void LibcameraSource::on_disconnected() {
  std::lock_guard lock(mutex_);
  lost_ = true;
  cv_.notify_all();
}

Result<CameraFrame> LibcameraSource::read(std::chrono::milliseconds timeout) {
  std::unique_lock lock(mutex_);
  if (lost_ || !running_) {
    return make_error(Errc::kDeviceLost,
                      fmt::format("libcamera camera '{}' was lost; waiting for reopen()", id_));
  }
  const bool woke = cv_.wait_for(lock, timeout, [&] { return ready_ || interrupted_ || lost_; });
  if (interrupted_) {
    interrupted_ = false;
    return make_error(Errc::kTimeout, "capture interrupted");
  }
  if (lost_) {
    return make_error(Errc::kDeviceLost,
                      fmt::format("libcamera camera '{}' was unplugged; guise retries", id_));
  }
  if (!woke || !ready_) {
    return make_error(Errc::kTimeout, fmt::format("no frame from libcamera camera '{}' in {} ms",
                                                  id_, timeout.count()));
  }
  lc::Request* request = std::exchange(ready_, nullptr);
  lock.unlock();
  const lc::FrameBuffer* buffer = request->findBuffer(stream_);
  Result<CameraFrame> frame = buffer ? convert(*buffer)
                                     : Result<CameraFrame>(make_error(Errc::kInternal,
                                                                      "request without buffer"));
  lock.lock();
  if (running_) requeue(request);
  return frame;
}

Result<CameraFrame> LibcameraSource::convert(const lc::FrameBuffer& buffer) {
  const auto& meta = buffer.metadata();
  if (meta.status != lc::FrameMetadata::FrameSuccess) {
    return make_error(Errc::kCorrupt, fmt::format("libcamera camera '{}': frame {} failed", id_,
                                                  meta.sequence));
  }
  const auto mit = mappings_.find(&buffer);
  if (mit == mappings_.end() || mit->second.planes.empty()) {
    return make_error(Errc::kInternal, "libcamera: unmapped frame buffer");
  }
  const auto& planes = mit->second.planes;
  const auto used0 = meta.planes().size() > 0 && meta.planes()[0].bytesused > 0
                         ? std::min<std::size_t>(meta.planes()[0].bytesused, planes[0].size())
                         : planes[0].size();

  std::span<const std::uint8_t> data;
  const std::size_t w = static_cast<std::size_t>(width_), h = static_cast<std::size_t>(height_);
  if (format_ == PixelFormat::kMjpeg) {
    data = planes[0].first(used0);
  } else if (format_ == PixelFormat::kYuyv) {
    if (stride_ == 0 || stride_ == w * 2) {
      data = planes[0].first(used0);
    } else {
      if (planes[0].size() < stride_ * (h - 1) + w * 2) {
        return make_error(Errc::kCorrupt, "libcamera: short YUYV frame");
      }
      packed_.resize(w * h * 2);
      for (std::size_t y = 0; y < h; ++y) {
        std::memcpy(packed_.data() + y * w * 2, planes[0].data() + y * stride_, w * 2);
      }
      data = packed_;
    }
  } else {  // NV12: Y plane then interleaved UV, possibly padded and in two planes
    const std::size_t stride = stride_ ? stride_ : w;
    const std::uint8_t* y_plane = planes[0].data();
    const std::uint8_t* uv_plane = planes.size() > 1 ? planes[1].data() : y_plane + stride * h;
    const std::size_t avail_uv = planes.size() > 1
                                     ? planes[1].size()
                                     : planes[0].size() - std::min(planes[0].size(), stride * h);
    if (planes[0].size() < stride * (h - 1) + w || avail_uv < stride * (h / 2 - 1) + w) {
      return make_error(Errc::kCorrupt, "libcamera: short NV12 frame");
    }
    packed_.resize(w * h * 3 / 2);
    for (std::size_t y = 0; y < h; ++y) {
      std::memcpy(packed_.data() + y * w, y_plane + y * stride, w);
    }
    for (std::size_t y = 0; y < h / 2; ++y) {
      std::memcpy(packed_.data() + w * h + y * w, uv_plane + y * stride, w);
    }
    data = packed_;
  }

  auto slot = pool_->acquire();
  if (!slot) {
    ++dropped_;
    return make_error(Errc::kBusy, fmt::format("libcamera camera '{}': all {} frame buffers are "
                                               "held by consumers; frame dropped",
                                               id_, pool_->capacity()));
  }
  TimestampNs ts = static_cast<TimestampNs>(meta.timestamp);
  const TimestampNs now = monotonic_now_ns();
  if (ts == 0 || std::llabs(now - ts) > kTimestampWindowNs) ts = now;
  CameraFrame frame(std::move(*slot), sequence_, ts);
  cv::Mat& bgr = frame.mutable_pixels(CaptureAccess::key());
  if (format_ == PixelFormat::kMjpeg) {
    auto size = decoder_.peek_size(data);
    if (!size || size->width != width_ || size->height != height_) {
      return make_error(Errc::kCorrupt,
                        fmt::format("libcamera camera '{}': bad MJPEG frame", id_));
    }
    if (auto r = decoder_.decode(data, bgr); !r) {
      return make_error(Errc::kCorrupt, fmt::format("libcamera camera '{}': {}", id_,
                                                    r.error().message));
    }
  } else if (!raw_to_bgr(format_, data, width_, height_, bgr)) {
    return make_error(Errc::kCorrupt,
                      fmt::format("libcamera camera '{}': short {} frame", id_,
                                  to_string(format_)));
  }
  ++sequence_;
  return frame;
}

Result<void> LibcameraSource::reopen() {
  {
    std::lock_guard lock(mutex_);
    if (!lost_ && running_) return {};
  }
  stop();
  // A fresh camera manager for each try. libcamera 0.0.3 (Debian 12) connects its hotplug
  // handler once more each time it runs, so the n-th media device added is matched 2^(n-1)
  // times over: after a dozen re-plugs the camera took seconds to come back, then half a
  // minute, then not within 40 s, and the handler's connections grew the heap. A manager
  // started now enumerates what is plugged in now, with one connection. libcamera allows
  // one manager per process: this source's camera is let go above, and its reference to
  // the old manager here, so that shared_manager() makes a new one.
  manager_.reset();
  std::string error;
  manager_ = shared_manager(&error);
  if (!manager_) {
    return make_error(Errc::kIo, fmt::format("libcamera camera '{}': {}", id_, error));
  }
  return start();
}

}  // namespace

bool libcamera_built() { return true; }

std::vector<std::string> list_libcamera_cameras() {
  std::string error;
  auto manager = shared_manager(&error);
  std::vector<std::string> ids;
  if (!manager) return ids;
  for (const auto& c : manager->cameras()) ids.push_back(c->id());
  return ids;
}

Result<std::unique_ptr<Source>> open_libcamera_source(const Spec& spec,
                                                      const CaptureRequest& request) {
  if (request.width <= 0 || request.height <= 0 || !(request.fps > 0)) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("'{}': asked for {}x{} at {} fps; width, height and fps must "
                                  "be positive",
                                  spec.str(), request.width, request.height, request.fps));
  }
  std::string error;
  auto manager = shared_manager(&error);
  if (!manager) return make_error(Errc::kIo, fmt::format("'{}': {}", spec.str(), error));
  std::string id = spec.target;
  if (id.empty()) {
    const auto cameras = manager->cameras();
    if (cameras.empty()) {
      return make_error(Errc::kNotFound,
                        fmt::format("'{}': libcamera finds no camera (is one plugged in? `cam "
                                    "--list` from libcamera-tools lists them); try "
                                    "--source v4l2:/dev/videoN or replay:FILE",
                                    spec.str()));
    }
    id = cameras.front()->id();
  } else if (!manager->get(id)) {
    return make_error(Errc::kNotFound, fmt::format("'{}': no libcamera camera '{}'; {}",
                                                   spec.str(), id, camera_list(*manager)));
  }
  auto source = std::make_unique<LibcameraSource>(manager, id, request);
  if (auto r = source->start(); !r) return r.error();
  return std::unique_ptr<Source>(std::move(source));
}

}  // namespace guise::io

#else  // !GUISE_HAVE_LIBCAMERA

#include <fmt/format.h>

namespace guise::io {

bool libcamera_built() { return false; }
std::vector<std::string> list_libcamera_cameras() { return {}; }

Result<std::unique_ptr<Source>> open_libcamera_source(const Spec& spec, const CaptureRequest&) {
  return make_error(Errc::kUnsupported,
                    fmt::format("'{}': this build has no libcamera support; install "
                                "libcamera-dev, rebuild, or use --source v4l2:/dev/videoN",
                                spec.str()));
}

}  // namespace guise::io

#endif
