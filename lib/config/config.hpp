#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/pixel_format.hpp"
#include "core/render_modes.hpp"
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
    /// [camera] format: auto (unset: the first of kCaptureFormats the camera offers) | yuyv |
    /// mjpeg | nv12 | i420
    std::optional<PixelFormat> format;
    double stall_timeout = 1.0;   ///< [camera] stall_timeout: seconds without a frame = stalled
    double reopen_interval = 1.0; ///< [camera] reopen_interval: seconds between reopen tries

    bool operator==(const Camera&) const = default;
  } camera;

  struct Output {
    /// [output] sinks: sink specs; empty (or "auto") = the PipeWire node when a server
    /// answers at start and the v4l2loopback device labelled "guise" when it is loaded
    std::vector<std::string> sinks;
    int width = 1280;                ///< [output] width (even)
    int height = 720;                ///< [output] height (even, at most 4320)
    int fps = 30;                    ///< [output] fps
    PixelFormat format = PixelFormat::kYuyv;  ///< [output] format: yuyv | i420

    bool operator==(const Output&) const = default;
  } output;

  struct Avatar {
    std::string name = "mask";  ///< [avatar] name: built-in name, package folder or image
    std::string directory;      ///< [avatar] directory: user avatars; empty = $XDG_DATA_HOME/guise/avatars

    bool operator==(const Avatar&) const = default;
  } avatar;

  struct Render {
    RenderBackend backend = RenderBackend::kAuto;  ///< [render] backend: auto | gles | cpu
    Framing framing = Framing::kPortrait;          ///< [render] framing: portrait | letterbox | keep
    MouthMode mouth = MouthMode::kUser;            ///< [render] mouth: user | synthetic
    std::string background = "auto"; ///< [render] background: auto | keep | blur | #rrggbb | image path
    double texture_weight = 1.0;      ///< [render] texture_weight: 0 switches the texture basis off

    bool operator==(const Render&) const = default;
  } render;

  struct Tracking {
    double smoothing = 1.0;        ///< [tracking] smoothing: One-Euro min cutoff (Hz); lower = smoother
    double smoothing_beta = 24.0;  ///< [tracking] smoothing_beta: cutoff gain per eye distance/s
    double switch_area_ratio = 1.5;  ///< [tracking] switch_area_ratio: a face this much larger may take over
    int switch_checks = 2;           ///< [tracking] switch_checks: consecutive checks (0.5 s apart) that must see it

    bool operator==(const Tracking&) const = default;
  } tracking;

  struct Transfer {
    double alpha = 0.001;       ///< [transfer] alpha: eq. 9 weight of ||R - I||^2
    double pose_damping = 0.0;  ///< [transfer] pose_damping: 0 = follow head translation fully

    bool operator==(const Transfer&) const = default;
  } transfer;

  struct Daemon {
    std::string log_level = "info";  ///< [daemon] log_level: trace | debug | info | warn | error
    std::string socket;              ///< [daemon] socket: empty = $XDG_RUNTIME_DIR/guise/control.sock

    bool operator==(const Daemon&) const = default;
  } daemon;

  bool operator==(const Config&) const = default;
};

/// \brief Checks every value of \p config against the rules the config file enforces (ranges,
/// even output sizes, enum names), e.g. after command-line overrides were applied.
///
/// Messages name the key (`camera.fps`), what is expected and an example; there is no file
/// position, so callers prefix where the value came from (`--fps`). All problems are reported,
/// one per line.
Result<void> validate(const Config& config);

/// \brief Parses TOML \p text (from \p origin, a path used in messages) over the defaults.
///
/// Unknown keys, wrongly typed and out-of-range values are errors that name
/// `origin:line:column`, the key, what was expected and what to write instead.
Result<Config> parse_config(std::string_view text, std::string_view origin);

/// \brief Like parse_config(), but over \p base: keys absent from \p text keep their value
/// in \p base (how drop-ins apply). Arrays such as output.sinks are replaced, not appended.
Result<Config> apply_config(const Config& base, std::string_view text, std::string_view origin);

/// \brief Sets one key of \p config from \p text (a value as `guisectl set` sends it), with
/// the very rule the file applies to that key: the one validation of each setting.
///
/// \p key is `table.key`, or a bare key that only one table has (`smoothing`). Numbers are
/// read with parse_number() (config/value.hpp): no spaces around them, no nan/inf/1e999.
/// Errors: kNotFound for an unknown key, kInvalidArgument (`KEY: what is allowed`) for a
/// bad value; \p config is then unchanged.
Result<void> set_value(Config& config, std::string_view key, std::string_view text);

/// \brief Every key the config file accepts, as `table.key`, in the order of the struct.
std::vector<std::string> config_keys();
/// \brief The values an enum key (`table.key`) takes, from the same table its parser,
/// validator and messages use; empty for other keys.
std::vector<std::string> config_choices(std::string_view key);

/// \brief The drop-ins of \p file: the regular `*.toml` files in `FILE.d/` (for guise.toml:
/// `guise.toml.d/`), sorted by name. An absent folder gives an empty list.
Result<std::vector<std::filesystem::path>> config_dropins(const std::filesystem::path& file);

/// \brief Loads the config: \p explicit_path if given (it must exist), otherwise the first
/// of $XDG_CONFIG_HOME/guise/guise.toml (~/.config/...), /etc/xdg/guise/guise.toml, and
/// finally the built-in defaults. The drop-ins of the chosen file (config_dropins()) are
/// applied after it in name order, then the result is validate()d. \p loaded_from receives
/// the file used (empty = defaults), \p dropins_loaded the drop-ins applied.
///
/// Every file read must be a regular file: a fifo or a device is refused with its path
/// (never opened in a way that blocks), so a reload cannot hang the daemon.
///
/// Errors: kNotFound for a missing explicit file, kIo for a file or folder that cannot be
/// read or is not a regular file, kInvalidArgument for bad content (each problem on its
/// own line, `file:line:col: ...`).
Result<Config> load_config(const std::optional<std::filesystem::path>& explicit_path,
                           std::filesystem::path* loaded_from = nullptr,
                           std::vector<std::filesystem::path>* dropins_loaded = nullptr);

/// \brief The files load_config() looks at when no explicit path is given, in order:
/// $XDG_CONFIG_HOME/guise/guise.toml (if XDG_CONFIG_HOME is absolute, else
/// $HOME/.config/guise/guise.toml), DIR/guise/guise.toml for each absolute DIR of
/// $XDG_CONFIG_DIRS, SYSCONFDIR/xdg/guise/guise.toml if the install's sysconfdir is not
/// /etc, then /etc/xdg/guise/guise.toml (the packaged file); no file twice.
std::vector<std::filesystem::path> config_search_path();

}  // namespace guise::config
