#pragma once

#include <string_view>

namespace guise::cli {

/// \brief The offline tools: they run the whole tracking and rendering stack, so they live in
/// their own program, guisectl-offline (tools/CMakeLists.txt). guisectl itself links only the
/// control protocol (it starts in a few milliseconds and does not load dlib, OpenGL or GLFW)
/// and hands these commands to guisectl-offline with the same arguments.
struct OfflineCommand {
  std::string_view name;
  std::string_view help;
};
inline constexpr OfflineCommand kOfflineCommands[] = {
    {"replay", "render a recording through the whole pipeline into a y4m file (one output frame "
               "per input frame)"},
    {"track", "Track the face in an image or video; write landmarks and head pose as CSV"},
    {"annotate", "place an avatar's 68 landmarks and pupils by hand in a window and save it as an "
                 "avatar package (for drawings, masks, non-human faces)"},
};

/// \return the help line of the offline command \p name (for the command's own definition).
constexpr std::string_view offline_help(std::string_view name) {
  for (const auto& c : kOfflineCommands)
    if (c.name == name) return c.help;
  return {};
}

}  // namespace guise::cli
