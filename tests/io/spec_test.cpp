#include "io/spec.hpp"

#include <gtest/gtest.h>

namespace guise::io {
namespace {

TEST(Spec, ParsesKindTargetAndOptions) {
  auto s = parse_spec("replay:/tmp/clip.mp4?loop=1&realtime=0", "source");
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s->kind, "replay");
  EXPECT_EQ(s->target, "/tmp/clip.mp4");
  EXPECT_TRUE(s->flag("loop", false).value());
  EXPECT_FALSE(s->flag("realtime", true).value());
  EXPECT_TRUE(s->flag("absent", true).value());
}

TEST(Spec, KindWithoutTarget) {
  auto s = parse_spec("preview", "sink");
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s->kind, "preview");
  EXPECT_TRUE(s->target.empty());
}

TEST(Spec, RejectsEmptyKindAndBadValues) {
  auto empty = parse_spec(":/dev/video0", "sink");
  ASSERT_FALSE(empty.ok());
  EXPECT_NE(empty.error().message.find("KIND:TARGET"), std::string::npos);
  auto s = parse_spec("replay:x?loop=maybe&n=12x", "source");
  ASSERT_TRUE(s.ok());
  EXPECT_FALSE(s->flag("loop", false).ok());
  EXPECT_FALSE(s->integer("n", 0).ok());
}

}  // namespace
}  // namespace guise::io
