// The committed tracking models built again from the registry data by the tools' own
// code (models/), compared byte for byte: the shape model (seconds) and the failure
// detector's SVM (about a minute), whose held-out figures are checked too. Label slow: `scripts/test --quick` leaves these out.
#include <cstdio>

#include <gtest/gtest.h>

#include "models/failure_training.hpp"
#include "models/training_data.hpp"
#include "support/data.hpp"
#include "track/aligner.hpp"
#include "track/detector.hpp"
#include "track/failure_detector.hpp"
#include "track/shape_model.hpp"

namespace guise::track {
namespace {

TEST(ShapeModel, CommittedFileIsWhatTheToolBuilds) {
  auto inputs = shape_model_inputs(default_data_dir());
  ASSERT_TRUE(inputs.ok()) << inputs.error().message;
  EXPECT_EQ(serialize_shape_model(build_shape_model(inputs.value())),
            guise::test::committed_model("shape_model.txt"))
      << "models/shape_model.txt is stale: rebuild it with build/models/build_shape_model "
         "--out models/shape_model.txt";
}

// Retrains the SVM from the registry data (about a minute) and compares bytes.
TEST(FailureDetector, CommittedFileIsWhatTheToolBuilds) {
  auto shape = parse_shape_model(guise::test::committed_model("shape_model.txt"), "models/shape_model.txt");
  ASSERT_TRUE(shape.ok());
  auto aligner = Aligner::load();
  ASSERT_TRUE(aligner.ok()) << aligner.error().message;
  auto images = failure_training_images(default_data_dir());
  ASSERT_TRUE(images.ok()) << images.error().message;
  DetectorOptions o;
  o.fallback_full_resolution = true;
  Detector det(o);
  FailureTrainingReport rep;
  const FailureModel m = train_failure_detector(images.value(), failure_reference_shape(shape->mean),
                                                *aligner.value(), det, kFailureTrainingSeed, &rep);
  std::printf("failure SVM: train %d pos / %d neg, held out %d pos / %d neg; threshold accepts "
              "%.1f%% of held-out positives, rejects %.1f%% of held-out negatives\n",
              rep.train_pos, rep.train_neg, rep.held_pos, rep.held_neg, 100 * rep.held_pos_accept,
              100 * rep.held_neg_reject);
  const auto held = [&](HeldOutKind k) { return rep.held_accept_of[static_cast<int>(k)]; };
  const auto count = [&](HeldOutKind k) { return rep.held_pos_of[static_cast<int>(k)]; };
  std::printf("held-out positives accepted: real %.1f%% of %d, low light %.1f%% of %d, drawn "
              "%.1f%% of %d\n",
              100 * held(HeldOutKind::kReal), count(HeldOutKind::kReal),
              100 * held(HeldOutKind::kLowLight), count(HeldOutKind::kLowLight),
              100 * held(HeldOutKind::kDrawn), count(HeldOutKind::kDrawn));
  // The calibration docs/models.md reports: real faces as before, drawn ones too, and the
  // misfits still mostly caught.
  EXPECT_GE(held(HeldOutKind::kReal), 0.98f);
  EXPECT_GE(held(HeldOutKind::kLowLight), 0.95f);
  EXPECT_GE(held(HeldOutKind::kDrawn), 0.95f);
  EXPECT_GE(rep.held_neg_reject, 0.75f);
  EXPECT_EQ(serialize_failure_model(m), guise::test::committed_model("failure_svm.txt"))
      << "models/failure_svm.txt is stale: rebuild it with build/models/train_failure_detector "
         "--shape-model models/shape_model.txt --out models/failure_svm.txt";
}

}  // namespace
}  // namespace guise::track
