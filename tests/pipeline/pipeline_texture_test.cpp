// The texture basis in the pipeline: loaded from the model folder, weight live.
#include <gtest/gtest.h>

#include "pipeline/pipeline.hpp"

namespace guise::pipeline {
namespace {

TEST(PipelineTexture, LoadsTheBasisAndSetsItsWeightLive) {
  Settings s;
  s.output = {640, 360, 30, PixelFormat::kYuyv};
  s.backend = render::Backend::kCpu;
  s.texture_weight = 0.5f;
  auto p = Pipeline::create(s);
  ASSERT_TRUE(p.ok()) << p.error().message;
  EXPECT_FALSE((*p)->renderer().texture_synth().empty()) << "models/texture_basis.txt not loaded";
  EXPECT_FLOAT_EQ((*p)->renderer().texture_weight(), 0.5f);
  ASSERT_TRUE((*p)->set_texture_weight(0.f).ok());
  EXPECT_FLOAT_EQ((*p)->renderer().texture_weight(), 0.f);
  EXPECT_FLOAT_EQ((*p)->settings().texture_weight, 0.f);
  auto bad = (*p)->set_texture_weight(-0.5f);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().message.find("0..1"), std::string::npos) << bad.error().message;
  EXPECT_FLOAT_EQ((*p)->renderer().texture_weight(), 0.f);
}

}  // namespace
}  // namespace guise::pipeline
