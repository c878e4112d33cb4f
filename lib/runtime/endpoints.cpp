#include "runtime/endpoints.hpp"

#include <fmt/format.h>

#include "io/devices.hpp"
#include "io/pipewire_sink.hpp"

namespace guise::runtime {

Result<void> resolve_endpoints(const config::Config& c, std::string& source,
                               std::vector<std::string>& sinks) {
  if (source.empty()) source = c.camera.source;
  if (source.empty()) {
    if (auto cam = io::find_camera_device()) {
      source = "v4l2:" + *cam;
    } else {
      return make_error(Errc::kNotFound,
                        "no camera found (no V4L2 capture device other than v4l2loopback); "
                        "name one with --source v4l2:/dev/videoN, or replay a recording "
                        "with --source replay:FILE, or set [camera] source in guise.toml");
    }
  }
  if (sinks.empty()) sinks = c.output.sinks;
  if (sinks.empty()) sinks.push_back("auto");
  std::vector<std::string> resolved;
  for (const auto& s : sinks) {
    if (s != "auto") {
      resolved.push_back(s);
      continue;
    }
    const std::size_t before = resolved.size();
    if (io::pipewire_server_reachable()) resolved.push_back("pipewire");
    if (auto dev = io::find_loopback_device("guise")) resolved.push_back("v4l2:" + *dev);
    if (resolved.size() == before) {
      return make_error(
          Errc::kNotFound,
          fmt::format("no output: no PipeWire server answers at {}{} and no v4l2loopback "
                      "device labelled 'guise' is loaded (load it with `modprobe v4l2loopback "
                      "exclusive_caps=1 card_label=guise`, see docs/devices.md); start "
                      "PipeWire, or name a sink: --sink pipewire (waits for a server), "
                      "--sink y4m:FILE.y4m, or [output] sinks in guise.toml",
                      io::pipewire_socket_path(),
                      io::pipewire_supported() ? "" : " (built without PipeWire)"));
    }
  }
  sinks = std::move(resolved);
  return {};
}

}  // namespace guise::runtime
