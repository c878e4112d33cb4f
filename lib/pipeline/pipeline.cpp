#include "pipeline/pipeline.hpp"

#include <fmt/format.h>

#include "avatar/load.hpp"

namespace guise::pipeline {

namespace {
// Frames alive at once: the output thread's last frame, the hand-over slot, the one being
// rendered, and one for a sink that is still writing.
constexpr std::size_t kOutputPoolSize = 4;
}  // namespace

Pipeline::Pipeline(const Settings& settings)
    : settings_(settings),
      pool_(settings.output.width, settings.output.height, CV_8UC3, kOutputPoolSize),
      neutral_({settings.output.width, settings.output.height}, settings.framing,
               settings.background) {}

Result<std::unique_ptr<Pipeline>> Pipeline::create(const Settings& settings) {
  if (settings.output.width < 16 || settings.output.height < 16 || settings.output.width % 2 ||
      settings.output.height % 2) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("output size {}x{}: width and height must be even and >= 16",
                                  settings.output.width, settings.output.height));
  }
  std::unique_ptr<Pipeline> p(new Pipeline(settings));
  if (auto r = p->use_avatar(settings.avatar); !r) return r.error();
  return p;
}

Result<avatar::Avatar> Pipeline::load(std::string_view ref) const {
  return avatar::load_avatar(ref, settings_.avatar_dir);
}

Result<void> Pipeline::use_avatar(std::string_view ref) {
  auto loaded = load(ref);
  if (!loaded) return loaded.error();
  use_avatar(std::move(*loaded));
  return {};
}

void Pipeline::use_avatar(avatar::Avatar avatar) {
  avatar_ = std::move(avatar);
  neutral_.set_avatar(avatar_);
}

Result<RenderedFrame> Pipeline::acquire(std::uint64_t sequence, TimestampNs timestamp) {
  auto buffer = pool_.acquire();
  if (!buffer) {
    return make_error(Errc::kBusy, "every output frame is in use; the frame is dropped");
  }
  return RenderedFrame(std::move(*buffer), sequence, timestamp);
}

Result<RenderedFrame> Pipeline::process(const CameraFrame& camera) {
  // Tracking, transfer and the warping renderer plug in here (issues 3-5). Until then the
  // avatar holds its neutral pose; the camera frame only paces and stamps the output.
  auto out = acquire(sequence_++, camera.timestamp());
  if (!out) return out;
  neutral_.render(*out);
  return out;
}

Result<RenderedFrame> Pipeline::rerender() {
  // The avatar holds its neutral pose until tracking drives it (see process()).
  return neutral();
}

Result<RenderedFrame> Pipeline::neutral() {
  auto out = acquire(sequence_++, monotonic_now_ns());
  if (!out) return out;
  neutral_.render(*out);
  return out;
}

}  // namespace guise::pipeline
