#include "track/failure_detector.hpp"


#include <gtest/gtest.h>

#include "support/data.hpp"
#include "track/aligner.hpp"
#include "track/detector.hpp"
#include "track/shape_model.hpp"

namespace guise::track {
namespace {

TEST(FailureDetector, ParseErrorsNameFileAndLine) {
  auto m = parse_failure_model("guise-failure-svm 1\npatch 7\n", "svm.txt");
  ASSERT_FALSE(m.ok());
  EXPECT_NE(m.error().message.find("svm.txt:2"), std::string::npos) << m.error().message;
}

TEST(FailureDetector, FlatPatchHasNoFeatures) {
  auto shape = parse_shape_model(guise::test::committed_model("shape_model.txt"), "models/shape_model.txt");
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
