#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/pixel_format.hpp"
#include "core/result.hpp"

namespace guise::config {

/// \brief Every setting of guised, with its built-in default.
///
/// config/guise.toml lists each key (commented out) with the same default; docs/config.md
/// describes them. Keep the three in step.
struct Config {
  struct Camera {
    std::string source;           ///< [camera] source: a source spec; empty = first V4L2 camera
    int width = 640;              ///< [camera] width: requested capture width
    int height = 480;             ///< [camera] height
    double fps = 30;              ///< [camera] fps
    std::string format = "auto";  ///< [camera] format: auto | yuyv | mjpeg | nv12
    double stall_timeout = 1.0;   ///< [camera] stall_timeout: seconds without a frame = stalled
    double reopen_interval = 1.0; ///< [camera] reopen_interval: seconds between reopen tries
  } camera;

  struct Output {
    std::vector<std::string> sinks;  ///< [output] sinks: sink specs; empty = auto (loopback "guise")
    int width = 1280;                ///< [output] width (even)
    int height = 720;                ///< [output] height (even)
    int fps = 30;                    ///< [output] fps
    PixelFormat format = PixelFormat::kYuyv;  ///< [output] format: yuyv | i420
  } output;

  struct Avatar {
    std::string name = "mask";  ///< [avatar] name: built-in name, package folder or image
    std::string directory;      ///< [avatar] directory: user avatars; empty = $XDG_DATA_HOME/guise/avatars
  } avatar;

  struct Render {
    std::string backend = "auto";     ///< [render] backend: auto | gles | cpu
    std::string framing = "portrait"; ///< [render] framing: portrait | letterbox | keep
    std::string mouth = "user";       ///< [render] mouth: user | synthetic
    std::string background = "keep"; ///< [render] background: keep | #rrggbb | image path
    double texture_weight = 1.0;      ///< [render] texture_weight: 0 switches the texture basis off
  } render;

  struct Tracking {
    double smoothing = 1.0;        ///< [tracking] smoothing: One-Euro min cutoff (Hz); lower = smoother
    double smoothing_beta = 0.05;  ///< [tracking] smoothing_beta: One-Euro speed coefficient
  } tracking;

  struct Transfer {
    double alpha = 0.001;       ///< [transfer] alpha: eq. 9 weight of ||R - I||^2
    double pose_damping = 0.0;  ///< [transfer] pose_damping: 0 = follow head translation fully
  } transfer;

  struct Daemon {
    std::string log_level = "info";  ///< [daemon] log_level: trace | debug | info | warn | error
    std::string socket;              ///< [daemon] socket: empty = $XDG_RUNTIME_DIR/guise/control.sock
  } daemon;
};

/// \brief Parses TOML \p text (from \p origin, a path used in messages) over the defaults.
///
/// Unknown keys, wrongly typed and out-of-range values are errors that name
/// `origin:line:column`, the key, what was expected and what to write instead.
Result<Config> parse_config(std::string_view text, std::string_view origin);

/// \brief Loads the config: \p explicit_path if given (it must exist), otherwise the first
/// of $XDG_CONFIG_HOME/guise/guise.toml (~/.config/...), /etc/guise/guise.toml, and
/// finally the built-in defaults. \p loaded_from receives the file used (empty = defaults).
Result<Config> load_config(const std::optional<std::filesystem::path>& explicit_path,
                           std::filesystem::path* loaded_from = nullptr);

/// \brief Checks ranges and enumerations of a whole config (after command-line overrides).
Result<void> validate(const Config& config);

/// \brief The files load_config() would look at, in order.
std::vector<std::filesystem::path> config_search_path();

}  // namespace guise::config
