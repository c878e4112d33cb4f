#include "io/replay_source.hpp"

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <filesystem>
#include <mutex>
#include <optional>
#include <vector>

#include <unistd.h>

#include <opencv2/imgproc.hpp>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "core/option_check.hpp"

namespace guise::io {
namespace {

namespace fs = std::filesystem;
using std::chrono::milliseconds;
using std::chrono::nanoseconds;

constexpr std::size_t kPoolSize = 4;
constexpr double kImageFolderFps = 30;

bool is_image(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  return ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".ppm" || ext == ".pgm" ||
         ext == ".bmp" || ext == ".tif" || ext == ".tiff" || ext == ".webp";
}

/// Decodes frames one at a time from a video file or an image folder.
class Decoder {
 public:
  virtual ~Decoder() = default;
  /// Reads the next frame into \p bgr; false at the end.
  virtual Result<bool> next(cv::Mat& bgr) = 0;
  virtual Result<void> rewind() = 0;
};

class VideoDecoder final : public Decoder {
 public:
  explicit VideoDecoder(std::string path) : path_(std::move(path)) {}
  Result<void> open() {
    if (!cap_.open(path_, cv::CAP_FFMPEG)) {
      return make_error(Errc::kCorrupt,
                        fmt::format("{}: FFmpeg cannot open this file as a video (not a video, "
                                    "or corrupt); check it with `ffprobe {}`", path_, path_));
    }
    return {};
  }
  Result<bool> next(cv::Mat& bgr) override {
    if (!cap_.read(bgr) || bgr.empty()) return false;
    if (bgr.channels() == 1) cv::cvtColor(bgr, bgr, cv::COLOR_GRAY2BGR);
    return true;
  }
  Result<void> rewind() override {
    cap_.release();
    return open();
  }
  double fps() const { return cap_.get(cv::CAP_PROP_FPS); }

 private:
  std::string path_;
  cv::VideoCapture cap_;
};

class FolderDecoder final : public Decoder {
 public:
  explicit FolderDecoder(std::vector<fs::path> files) : files_(std::move(files)) {}
  Result<bool> next(cv::Mat& bgr) override {
    if (index_ >= files_.size()) return false;
    const fs::path& p = files_[index_++];
    bgr = cv::imread(p.string(), cv::IMREAD_COLOR);
    if (bgr.empty()) {
      return make_error(Errc::kCorrupt, fmt::format("{}: cannot decode this image", p.string()));
    }
    return true;
  }
  Result<void> rewind() override {
    index_ = 0;
    return {};
  }

 private:
  std::vector<fs::path> files_;
  std::size_t index_ = 0;
};

class ReplaySource final : public Source {
 public:
  ReplaySource(std::unique_ptr<Decoder> decoder, cv::Mat first, double fps, std::string path,
               ReplayOptions options)
      : decoder_(std::move(decoder)),
        pending_(std::move(first)),
        has_pending_(true),
        fps_(fps),
        path_(std::move(path)),
        options_(options),
        pool_(pending_.cols, pending_.rows, CV_8UC3, kPoolSize),
        next_stall_(static_cast<std::uint64_t>(std::max(0L, options.stall_at))) {}

  Result<CameraFrame> read(milliseconds timeout) override {
    const TimestampNs deadline = monotonic_now_ns() + nanoseconds(timeout).count();
    // A simulated stall: nothing arrives until it is over (or the caller gives up).
    if (options_.stall_at > 0 && delivered_ == next_stall_ && !stalled_) {
      if (stall_until_ == 0) stall_until_ = monotonic_now_ns() + options_.stall_for_ms * 1'000'000;
      if (!wait_until(std::min(deadline, stall_until_))) return interrupted();
      if (monotonic_now_ns() < stall_until_) {
        return make_error(Errc::kTimeout, fmt::format("replay:{}: stalled (simulated)", path_));
      }
      stalled_ = true;
      if (options_.stall_every > 0) {  // the next one: armed again
        next_stall_ += static_cast<std::uint64_t>(options_.stall_every);
        stall_until_ = 0;
        stalled_ = false;
      }
    }
    if (!has_pending_) {
      auto more = decoder_->next(pending_);
      if (!more) return more.error();
      if (!*more) {
        if (!options_.loop) {
          return make_error(Errc::kEndOfStream, fmt::format("replay:{}: end of recording", path_));
        }
        if (auto r = decoder_->rewind(); !r) return r.error();
        auto again = decoder_->next(pending_);
        if (!again) return again.error();
        if (!*again) return make_error(Errc::kEndOfStream, "replay:" + path_ + ": empty");
      }
      has_pending_ = true;
    }
    if (options_.realtime) {
      const TimestampNs period = static_cast<TimestampNs>(1e9 / fps_);
      if (next_due_ == 0) next_due_ = monotonic_now_ns();
      if (next_due_ > deadline) {
        if (!wait_until(deadline)) return interrupted();
        return make_error(Errc::kTimeout, "replay:" + path_ + ": next frame not due yet");
      }
      if (!wait_until(next_due_)) return interrupted();
      next_due_ += period;
      // A consumer that fell far behind must not get a burst of catch-up frames.
      next_due_ = std::max(next_due_, monotonic_now_ns() - period);
    }
    auto buffer = pool_.acquire();
    if (!buffer) {
      return make_error(Errc::kBusy, "replay: every frame buffer is in use (consumer too slow)");
    }
    if (pending_.size() != buffer->mat().size()) {
      return make_error(Errc::kUnsupported,
                        fmt::format("{}: frame size changed from {}x{} to {}x{} inside the "
                                    "recording; re-encode it at one size", path_, pool_.width(),
                                    pool_.height(), pending_.cols, pending_.rows));
    }
    // Real time: stamped when delivered, like a camera. Otherwise the recording's own
    // time, so offline runs (guisectl replay) are deterministic.
    const TimestampNs stamp = options_.realtime
                                  ? monotonic_now_ns()
                                  : static_cast<TimestampNs>(static_cast<double>(delivered_) * 1e9 / fps_);
    CameraFrame frame(std::move(*buffer), delivered_++, stamp);
    pending_.copyTo(frame.mutable_pixels(CaptureAccess::key()));
    has_pending_ = false;  // the decoder refills pending_ in place: no allocation per frame
    return frame;
  }

  SourceInfo info() const override {
    return {fmt::format("replay:{} {}x{} {:.2f} fps", path_, pool_.width(), pool_.height(), fps_),
            pool_.width(), pool_.height(), fps_};
  }

  void interrupt() override {
    std::lock_guard lock(mutex_);
    interrupted_ = true;
    cv_.notify_all();
  }

 private:
  /// Sleeps until \p t (monotonic); false if interrupted.
  bool wait_until(TimestampNs t) {
    std::unique_lock lock(mutex_);
    while (!interrupted_) {
      const TimestampNs now = monotonic_now_ns();
      if (now >= t) return true;
      cv_.wait_for(lock, nanoseconds(t - now));
    }
    return false;
  }
  Error interrupted() {
    std::lock_guard lock(mutex_);
    interrupted_ = false;
    return make_error(Errc::kTimeout, "replay:" + path_ + ": interrupted");
  }

  std::unique_ptr<Decoder> decoder_;
  cv::Mat pending_;
  bool has_pending_ = false;
  double fps_;
  std::string path_;
  ReplayOptions options_;
  BufferPool pool_;
  std::uint64_t delivered_ = 0;
  TimestampNs next_due_ = 0;
  std::uint64_t next_stall_;  // the frame number before which the next stall comes
  TimestampNs stall_until_ = 0;
  bool stalled_ = false;
  std::mutex mutex_;
  std::condition_variable cv_;
  bool interrupted_ = false;
};

}  // namespace

Result<std::unique_ptr<Source>> open_replay_source(const Spec& spec, ReplayOptions options) {
  const std::string& path = spec.target;
  if (path.empty()) {
    return make_error(Errc::kInvalidArgument, "replay source needs a path: replay:PATH");
  }
  auto loop = spec.flag("loop", options.loop);
  auto realtime = spec.flag("realtime", options.realtime);
  auto stall_at = spec.integer("stall_at", options.stall_at);
  auto stall_for = spec.integer("stall_for", options.stall_for_ms);
  auto stall_every = spec.integer("stall_every", options.stall_every);
  for (const auto* r : {&loop, &realtime}) if (!*r) return r->error();
  for (const auto* r : {&stall_at, &stall_for, &stall_every}) if (!*r) return r->error();
  for (const auto& [key, value] : spec.options) {
    if (key != "loop" && key != "realtime" && key != "stall_at" && key != "stall_for" &&
        key != "stall_every") {
      return make_error(Errc::kInvalidArgument,
                        fmt::format("'{}': unknown replay option '{}'; known: loop, realtime, "
                                    "stall_at, stall_for, stall_every", spec.str(), key));
    }
  }
  options.loop = *loop;
  options.realtime = *realtime;
  options.stall_at = *stall_at;
  options.stall_for_ms = *stall_for;
  options.stall_every = *stall_every;
  if (auto ok = options.validate(); !ok) {
    return make_error(ok.error().code, fmt::format("'{}': {}", spec.str(), ok.error().message));
  }

  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (ec || !fs::exists(st)) {
    return make_error(Errc::kNotFound, fmt::format("{}: no such file or folder", path));
  }
  std::unique_ptr<Decoder> decoder;
  double fps = kImageFolderFps;
  if (fs::is_directory(st)) {
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(path, ec)) {
      if (e.is_regular_file() && is_image(e.path())) files.push_back(e.path());
    }
    std::sort(files.begin(), files.end());
    if (files.empty()) {
      return make_error(Errc::kNotFound, fmt::format("{}: the folder holds no images (png, jpg, "
                                                     "ppm, bmp, tif, webp)", path));
    }
    decoder = std::make_unique<FolderDecoder>(std::move(files));
  } else {
    if (access(path.c_str(), R_OK) != 0) {
      return make_error(Errc::kIo, fmt::format("{}: not readable (permission denied)", path));
    }
    auto video = std::make_unique<VideoDecoder>(path);
    if (auto r = video->open(); !r) return r.error();
    fps = video->fps();
    if (!(fps > 0 && fps < 1000)) fps = kImageFolderFps;
    decoder = std::move(video);
  }
  cv::Mat first;
  auto got = decoder->next(first);
  if (!got) return got.error();
  if (!*got) {
    return make_error(Errc::kCorrupt, fmt::format("{}: holds no decodable frame (empty, truncated "
                                                  "or corrupt); check it with `ffprobe {}`",
                                                  path, path));
  }
  return std::unique_ptr<Source>(
      std::make_unique<ReplaySource>(std::move(decoder), std::move(first), fps, path, options));
}

Result<void> ReplayOptions::validate() const {
  return OptionCheck("replay options")
      .at_least("stall_at", stall_at, 0)
      .at_least("stall_for", stall_for_ms, 0)
      .at_least("stall_every", stall_every, 0)
      .result();
}

}  // namespace guise::io
