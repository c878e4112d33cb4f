#pragma once

#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <string_view>

namespace guise::config {

/// \brief Optimal-string-alignment distance between \p a and \p b, ignoring ASCII case:
/// insertions, deletions, substitutions and swaps of neighbours cost 1 each.
std::size_t edit_distance(std::string_view a, std::string_view b);

/// \brief The candidate closest to \p word, if it is close enough to be a likely typo
/// (distance at most 2, and less than half the candidate's length for short names), or
/// failing that the first candidate that starts with \p word or is its start ("warning"
/// -> "warn"), at least three letters long.
std::optional<std::string> closest_match(std::string_view word,
                                         std::span<const std::string_view> candidates);

}  // namespace guise::config
