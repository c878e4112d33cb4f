#include "track/failure_detector.hpp"
#include "models/failure_training.hpp"

#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include "support/data.hpp"
#include "track/aligner.hpp"
#include "track/detector.hpp"
#include "track/shape_model.hpp"
#include "models/training_data.hpp"

namespace guise::track {
namespace {

std::string committed(const char* name) {
  std::ifstream in(guise::test::source_dir() / "models" / name, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// Retrains the SVM from the registry data (about a minute) and compares bytes.
TEST(FailureDetector, CommittedFileIsWhatTheToolBuilds) {
  auto shape = parse_shape_model(committed("shape_model.txt"), "models/shape_model.txt");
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
  EXPECT_EQ(serialize_failure_model(m), committed("failure_svm.txt"))
      << "models/failure_svm.txt is stale: rebuild it with build/models/train_failure_detector "
         "--shape-model models/shape_model.txt --out models/failure_svm.txt";
}

TEST(FailureDetector, ParseErrorsNameFileAndLine) {
  auto m = parse_failure_model("guise-failure-svm 1\npatch 7\n", "svm.txt");
  ASSERT_FALSE(m.ok());
  EXPECT_NE(m.error().message.find("svm.txt:2"), std::string::npos) << m.error().message;
}

TEST(FailureDetector, FlatPatchHasNoFeatures) {
  auto shape = parse_shape_model(committed("shape_model.txt"), "models/shape_model.txt");
  ASSERT_TRUE(shape.ok());
  const Shape2D ref = failure_reference_shape(shape->mean);
  const cv::Mat grey(200, 200, CV_8UC1, cv::Scalar(128));
  Shape2D pts = ref * 4.f;
  FailureFeature f;
  cv::Mat scratch;
  EXPECT_FALSE(failure_features(grey, pts, ref, f, scratch));
}

}  // namespace
}  // namespace guise::track
