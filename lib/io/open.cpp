#include "io/open.hpp"

#include <fmt/format.h>

#include "io/pipewire_sink.hpp"
#include "io/y4m_sink.hpp"

namespace guise::io {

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
