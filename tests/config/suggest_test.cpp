#include "config/suggest.hpp"

#include <array>
#include <string_view>

#include <gtest/gtest.h>

namespace guise::config {
namespace {

TEST(EditDistance, CountsEditsAndNeighbourSwapsAsOne) {
  EXPECT_EQ(edit_distance("fps", "fps"), 0u);
  EXPECT_EQ(edit_distance("fsp", "fps"), 1u);     // swap
  EXPECT_EQ(edit_distance("widht", "width"), 1u); // swap
  EXPECT_EQ(edit_distance("heigt", "height"), 1u);
  EXPECT_EQ(edit_distance("FPS", "fps"), 0u);     // case is ignored
  EXPECT_EQ(edit_distance("", "abc"), 3u);
  EXPECT_EQ(edit_distance("kitten", "sitting"), 3u);
}

TEST(ClosestMatch, SuggestsOnlyLikelyTypos) {
  constexpr std::array<std::string_view, 4> kKeys = {"width", "height", "fps", "format"};
  EXPECT_EQ(closest_match("fsp", kKeys), "fps");
  EXPECT_EQ(closest_match("hieght", kKeys), "height");
  EXPECT_EQ(closest_match("fromat", kKeys), "format");
  EXPECT_EQ(closest_match("colour", kKeys), std::nullopt);
  // Three letters, all different: no resemblance, even though the distance is small.
  EXPECT_EQ(closest_match("dir", kKeys), std::nullopt);
  constexpr std::array<std::string_view, 3> kLevels = {"info", "warn", "error"};
  EXPECT_EQ(closest_match("warning", kLevels), "warn");  // a longer spelling
  EXPECT_EQ(closest_match("inf", kLevels), "info");
  EXPECT_EQ(closest_match("er", kLevels), std::nullopt); // too short to tell
}

}  // namespace
}  // namespace guise::config
