#pragma once
// The six basic expressions (Ekman's): what the expression synthesis knows, what the
// guided capture asks for by default, and what the annotation window offers keyframes for.

#include <algorithm>
#include <array>
#include <string_view>

namespace guise {

/// \brief Whether \p name may name an expression: an avatar's keyframe and the user's
/// matching expression in a profile. 1-64 ASCII letters, digits, '-' and '_' ("joy",
/// "big-smile"), so a name means the same in avatar.json, profile.json and on the command
/// line.
inline bool valid_keyframe_name(std::string_view name) {
  return !name.empty() && name.size() <= 64 && std::all_of(name.begin(), name.end(), [](char ch) {
    return (ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') || (ch >= '0' && ch <= '9') ||
           ch == '-' || ch == '_';
  });
}
/// \brief valid_keyframe_name()'s rule in words, for the messages that refuse a name.
inline constexpr std::string_view kKeyframeNameRule =
    "1-64 letters, digits, '-' or '_' (like joy, surprise)";

/// \brief The six basic expressions, in this order (also that of the synthesis).
inline constexpr std::array<std::string_view, 6> kBasicExpressions = {
    "anger", "disgust", "fear", "joy", "sadness", "surprise"};

}  // namespace guise
