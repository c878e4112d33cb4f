#pragma once
// The six basic expressions (Ekman's): what the expression synthesis knows, what the
// guided capture asks for by default, and what the annotation window offers keyframes for.

#include <array>
#include <string_view>

namespace guise {

/// \brief The six basic expressions, in this order (also that of the synthesis).
inline constexpr std::array<std::string_view, 6> kBasicExpressions = {
    "anger", "disgust", "fear", "joy", "sadness", "surprise"};

}  // namespace guise
