// The texture basis trained again from the clip (tracking it takes a few seconds, the
// training more): the committed file is what the tool builds, byte for byte, and it
// explains held-out frames. Label slow: `scripts/test --quick` leaves these out.
#include <gtest/gtest.h>

#include <iostream>

#include "models/training_data.hpp"
#include "render/texture_basis.hpp"
#include "support/data.hpp"

namespace guise::render {
namespace {

// The held-out frames' texture change must be explained at least this much (fraction of
// its mean square): a real improvement over adding nothing, with room for the thin data
// (the committed model explains more; the test prints the figure).
constexpr double kMinHeldOutExplained = 0.05;

struct Trained {
  TextureBasis basis;
  TextureTrainingReport report;
  std::string error;
};

// Tracking the clip takes a few seconds: once per test binary.
const Trained& trained() {
  static const Trained t = [] {
    Trained r;
    auto clip = track::tracked_clip(guise::test::data_path("carphone.mp4").parent_path());
    if (!clip) {
      r.error = clip.error().message;
      return r;
    }
    const auto split = texture_training_split(*clip);
    r.basis = train_texture_basis(split.train, split.held_out, &r.report);
    return r;
  }();
  return t;
}

TEST(TextureBasis, CommittedFileIsWhatTheToolBuilds) {
  const Trained& t = trained();
  ASSERT_TRUE(t.error.empty()) << t.error;
  EXPECT_EQ(serialize_texture_basis(t.basis), guise::test::committed_model("texture_basis.txt"))
      << "models/texture_basis.txt is stale: rebuild it with build/models/train_texture_basis "
         "--out models/texture_basis.txt";
}

TEST(TextureBasis, PredictsHeldOutClipFramesBetterThanNothing) {
  const Trained& t = trained();
  ASSERT_TRUE(t.error.empty()) << t.error;
  const auto& r = t.report;
  std::cout << "[ measured ] texture basis: " << r.train_frames << " training / "
            << r.held_out_frames << " held-out frames; held-out MSE " << r.held_out_mse_zero
            << " -> " << r.held_out_mse_model << " grey^2 (" << 100 * r.held_out_explained()
            << "% explained); training " << r.train_mse_zero << " -> " << r.train_mse_model << "\n";
  RecordProperty("held_out_explained", std::to_string(r.held_out_explained()));
  EXPECT_GE(r.train_frames, 60);
  EXPECT_GE(r.held_out_frames, 20);
  EXPECT_LT(r.held_out_mse_model, r.held_out_mse_zero);
  EXPECT_GE(r.held_out_explained(), kMinHeldOutExplained);
}

}  // namespace
}  // namespace guise::render
