// Placeholder until the V4L2/libcamera/preview backends land (branch v4l2); they
// replace this file. Every entry point reports that the backend is not built.
#include "io/devices.hpp"

namespace guise::io {
namespace {
Error not_built(const Spec& spec) {
  return make_error(Errc::kUnsupported, "'" + spec.str() + "': this build has no " + spec.kind +
                                            " backend yet");
}
}  // namespace
Result<std::unique_ptr<Source>> open_v4l2_source(const Spec& s, const CaptureRequest&) { return not_built(s); }
Result<std::unique_ptr<Source>> open_libcamera_source(const Spec& s, const CaptureRequest&) { return not_built(s); }
Result<std::unique_ptr<Sink>> open_v4l2_sink(const Spec& s, const OutputFormat&) { return not_built(s); }
Result<std::unique_ptr<Sink>> open_preview_sink(const Spec& s, const OutputFormat&) { return not_built(s); }
std::optional<std::string> find_camera_device() { return std::nullopt; }
std::optional<std::string> find_loopback_device(std::string_view) { return std::nullopt; }
}  // namespace guise::io
