#include "config/suggest.hpp"

#include <algorithm>
#include <cctype>
#include <vector>

namespace guise::config {

std::size_t edit_distance(std::string_view a, std::string_view b) {
  const auto lower = [](char c) {
    return static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  };
  const std::size_t n = a.size();
  const std::size_t m = b.size();
  // Three rows suffice: a swap looks two rows back.
  std::vector<std::size_t> prev2(m + 1), prev(m + 1), cur(m + 1);
  for (std::size_t j = 0; j <= m; ++j) prev[j] = j;
  for (std::size_t i = 1; i <= n; ++i) {
    cur[0] = i;
    for (std::size_t j = 1; j <= m; ++j) {
      const bool same = lower(a[i - 1]) == lower(b[j - 1]);
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (same ? 0 : 1)});
      if (i > 1 && j > 1 && lower(a[i - 1]) == lower(b[j - 2]) &&
          lower(a[i - 2]) == lower(b[j - 1])) {
        cur[j] = std::min(cur[j], prev2[j - 2] + 1);
      }
    }
    std::swap(prev2, prev);
    std::swap(prev, cur);
  }
  return prev[m];
}

std::optional<std::string> closest_match(std::string_view word,
                                         std::span<const std::string_view> candidates) {
  constexpr std::size_t kMaxTypos = 2;
  std::optional<std::string> best;
  std::size_t best_distance = kMaxTypos + 1;
  for (std::string_view c : candidates) {
    const std::size_t d = edit_distance(word, c);
    // "fps" -> "dir" is 3 edits of 3 letters: no resemblance. Require most letters to match.
    const std::size_t limit = std::min(kMaxTypos, std::max<std::size_t>(1, (c.size() - 1) / 2));
    if (d <= limit && d < best_distance) {
      best = std::string(c);
      best_distance = d;
    }
  }
  if (best) return best;
  // "warning" for "warn", "synth" for "synthetic": a shortened or lengthened word.
  constexpr std::size_t kMinPrefix = 3;
  for (std::string_view c : candidates) {
    const std::size_t n = std::min(word.size(), c.size());
    if (n >= kMinPrefix && edit_distance(word.substr(0, n), c.substr(0, n)) == 0) {
      return std::string(c);
    }
  }
  return std::nullopt;
}

}  // namespace guise::config
