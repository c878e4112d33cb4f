#include "io/open.hpp"

#include <filesystem>
#include <mutex>

#include <fmt/format.h>

#include "io/pipewire_sink.hpp"
#include "io/y4m_sink.hpp"

namespace guise::io {
namespace {

// A V4L2 camera named by a path that is not there yet (not plugged in, or its driver not
// loaded): stands in for it until reopen() finds the node, then forwards to it.
class WaitingSource final : public Source {
 public:
  WaitingSource(Spec spec, const CaptureRequest& request)
      : spec_(std::move(spec)),
        request_(request),
        message_(fmt::format("camera '{}' does not exist yet; guise waits for it and opens it "
                             "when it appears",
                             spec_.target)) {
    info_.width = request.width;
    info_.height = request.height;
    info_.fps = request.fps;
    info_.description = fmt::format("v4l2:{} (not there yet)", spec_.target);
  }

  Result<CameraFrame> read(std::chrono::milliseconds timeout) override {
    if (Source* s = inner()) return s->read(timeout);
    return make_error(Errc::kDeviceLost, message_);
  }
  Result<void> reopen() override {
    if (Source* s = inner()) return s->reopen();
    auto opened = open_v4l2_source(spec_, request_);
    if (!opened) {
      std::error_code ec;
      if (opened.error().code == Errc::kNotFound && !std::filesystem::exists(spec_.target, ec)) {
        return make_error(Errc::kNotFound, message_);
      }
      return opened.error();
    }
    std::lock_guard lock(mutex_);
    inner_ = std::move(*opened);
    return {};
  }
  Result<void> restart() override {
    if (Source* s = inner()) return s->restart();
    return reopen();
  }
  SourceInfo info() const override {
    std::lock_guard lock(mutex_);
    return inner_ ? inner_->info() : info_;
  }
  void interrupt() override {
    std::lock_guard lock(mutex_);
    if (inner_) inner_->interrupt();
  }
  const std::string& message() const { return message_; }

 private:
  // Set once, by the capture thread, which is also the only caller of read()/reopen().
  Source* inner() const {
    std::lock_guard lock(mutex_);
    return inner_.get();
  }

  Spec spec_;
  CaptureRequest request_;
  std::string message_;
  SourceInfo info_;
  mutable std::mutex mutex_;
  std::unique_ptr<Source> inner_;
};

}  // namespace

Result<std::unique_ptr<Source>> open_source(std::string_view text, const CaptureRequest& request,
                                            ReplayOptions replay_defaults) {
  auto spec = parse_spec(text, "source");
  if (!spec) return spec.error();
  if (spec->kind == "v4l2") return open_v4l2_source(*spec, request);
  if (spec->kind == "libcamera") return open_libcamera_source(*spec, request);
  if (spec->kind == "replay") return open_replay_source(*spec, replay_defaults);
  return make_error(Errc::kInvalidArgument,
                    fmt::format("source '{}': unknown kind '{}'; use v4l2:/dev/videoN, "
                                "v4l2:CARD-NAME, libcamera:ID or replay:PATH", text, spec->kind));
}

Result<std::unique_ptr<Source>> open_source_or_wait(std::string_view text,
                                                    const CaptureRequest& request,
                                                    ReplayOptions replay_defaults,
                                                    std::string* waiting) {
  if (waiting) waiting->clear();
  auto source = open_source(text, request, replay_defaults);
  if (source || source.error().code != Errc::kNotFound) return source;
  auto spec = parse_spec(text, "source");
  std::error_code ec;
  if (!spec || spec->kind != "v4l2" || spec->target.empty() || spec->target.front() != '/' ||
      std::filesystem::exists(spec->target, ec)) {
    return source;
  }
  auto absent = std::make_unique<WaitingSource>(std::move(*spec), request);
  if (waiting) *waiting = absent->message();
  return std::unique_ptr<Source>(std::move(absent));
}

Result<std::unique_ptr<Sink>> open_sink(std::string_view text, const OutputFormat& format) {
  auto spec = parse_spec(text, "sink");
  if (!spec) return spec.error();
  if (spec->kind == "v4l2") return open_v4l2_sink(*spec, format);
  if (spec->kind == "y4m") return open_y4m_sink(*spec, format);
  if (spec->kind == "preview") return open_preview_sink(*spec, format);
  if (spec->kind == "pipewire") return open_pipewire_sink(*spec, format);
  return make_error(Errc::kInvalidArgument,
                    fmt::format("sink '{}': unknown kind '{}'; use v4l2:/dev/videoN, "
                                "v4l2:guise, y4m:PATH, pipewire, pipewire:NAME or preview",
                                text, spec->kind));
}

}  // namespace guise::io
