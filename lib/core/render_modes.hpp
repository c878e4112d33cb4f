#pragma once
// The renderer's modes that are also settings (config [render] backend, framing, mouth;
// guisectl options): each an enum with one table of its names. The config parser, the
// renderer, guisectl and the docs test all read these tables, so a mode is added in one
// place. Header-only, no OpenCV: the config library and guisectl's control side use it.

#include <cstddef>
#include <optional>
#include <string>
#include <string_view>

#include "core/result.hpp"

namespace guise {

/// \brief Which warp implementation renders (config `render.backend`).
enum class RenderBackend {
  kAuto,  ///< GLES when an EGL display on a GPU exists (not llvmpipe/softpipe), else CPU
  kGles,  ///< GLES on any EGL display, llvmpipe included; an error if there is none
  kCpu,   ///< cv::remap on the calling thread
};

/// \brief How the avatar image is placed in the output frame (config `render.framing`).
enum class Framing {
  kPortrait,   ///< crop and scale so the face sits like a user's in a call (~1/3 of the height)
  kLetterbox,  ///< the whole image, scaled to fit, bars in the background colour
  kKeep,       ///< the whole image stretched to the output, nothing moved
};

/// \brief What fills the avatar's open mouth (config `render.mouth`).
enum class MouthMode {
  kUser,       ///< the user's oral cavity, warped in, while tracking is confident
  kSynthetic,  ///< a dark interior drawn from the avatar's own colours; no camera pixel
};

/// \brief One value of a mode and its name in config files, options and messages.
template <typename E>
struct ModeName {
  E value;
  std::string_view name;
};

inline constexpr ModeName<RenderBackend> kRenderBackends[] = {
    {RenderBackend::kAuto, "auto"}, {RenderBackend::kGles, "gles"}, {RenderBackend::kCpu, "cpu"}};
inline constexpr ModeName<Framing> kFramings[] = {
    {Framing::kPortrait, "portrait"}, {Framing::kLetterbox, "letterbox"}, {Framing::kKeep, "keep"}};
inline constexpr ModeName<MouthMode> kMouthModes[] = {{MouthMode::kUser, "user"},
                                                      {MouthMode::kSynthetic, "synthetic"}};

/// \brief The name of \p value in \p table; empty for a value the table lacks.
template <typename E, std::size_t N>
constexpr std::string_view mode_name(const ModeName<E> (&table)[N], E value) {
  for (const auto& m : table) {
    if (m.value == value) return m.name;
  }
  return {};
}

/// \brief The value named \p name in \p table, if any.
template <typename E, std::size_t N>
constexpr std::optional<E> find_mode(const ModeName<E> (&table)[N], std::string_view name) {
  for (const auto& m : table) {
    if (m.name == name) return m.value;
  }
  return std::nullopt;
}

/// \brief "a, b or c": the names of \p table, for messages.
template <typename E, std::size_t N>
std::string mode_names(const ModeName<E> (&table)[N]) {
  std::string out;
  for (std::size_t i = 0; i < N; ++i) {
    if (i > 0) out += i + 1 == N ? " or " : ", ";
    out += table[i].name;
  }
  return out;
}

namespace detail {
template <typename E, std::size_t N>
Result<E> parse_mode(const ModeName<E> (&table)[N], std::string_view name, std::string_view what) {
  if (auto v = find_mode(table, name)) return *v;
  return Error{Errc::kInvalidArgument,
               "'" + std::string(name) + "' is not a " + std::string(what) + ": use " + mode_names(table)};
}
}  // namespace detail

inline std::string_view to_string(RenderBackend v) { return mode_name(kRenderBackends, v); }
inline std::string_view to_string(Framing v) { return mode_name(kFramings, v); }
inline std::string_view to_string(MouthMode v) { return mode_name(kMouthModes, v); }

/// \brief Parses a mode's name; an unknown name is an error that lists the choices.
inline Result<RenderBackend> parse_backend(std::string_view name) {
  return detail::parse_mode(kRenderBackends, name, "render backend");
}
inline Result<Framing> parse_framing(std::string_view name) {
  return detail::parse_mode(kFramings, name, "framing");
}
inline Result<MouthMode> parse_mouth_mode(std::string_view name) {
  return detail::parse_mode(kMouthModes, name, "mouth mode");
}

}  // namespace guise
