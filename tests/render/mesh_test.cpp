#include "render/mesh.hpp"

#include <gtest/gtest.h>

#include <set>

#include "render/framing.hpp"
#include "render_support.hpp"

namespace guise::render {
namespace {

constexpr double kAreaTolerance = 1e-3;  // relative
constexpr float kSimilarityTolerance = 1e-3f;

avatar::Landmarks framed_points(const avatar::Avatar& a, cv::Size out, Framing f) {
  const cv::Mat m = framing_transform(a, out, f);
  avatar::Landmarks p;
  for (int i = 0; i < 68; ++i) {
    const double x = a.landmarks(i, 0), y = a.landmarks(i, 1);
    p(i, 0) =
        static_cast<float>(m.at<double>(0, 0) * x + m.at<double>(0, 1) * y + m.at<double>(0, 2));
    p(i, 1) =
        static_cast<float>(m.at<double>(1, 0) * x + m.at<double>(1, 1) * y + m.at<double>(1, 2));
  }
  return p;
}

TEST(Mesh, CoversTheWholeFrameWithoutFlippedTrianglesForEveryBuiltinAvatar) {
  const cv::Size out(1280, 720);
  for (const auto& name : avatar::builtin_avatar_names()) {
    for (Framing f : {Framing::kPortrait, Framing::kLetterbox, Framing::kKeep}) {
      const auto a = avatar::make_builtin_avatar(name, 512).value();
      auto mesh = build_mesh(framed_points(a, out, f), out);
      ASSERT_TRUE(mesh.ok()) << mesh.error().message;
      double area = 0;
      for (const auto& t : mesh->triangles) {
        const double a2 = signed_area2(mesh->vertices, t);
        EXPECT_GT(a2, 0) << name << ": flipped or empty triangle";
        area += a2 / 2;
      }
      // The border vertices sit half a pixel outside: the hull is exactly the frame.
      EXPECT_NEAR(area / out.area(), 1.0, kAreaTolerance) << name;
      // Support points exist (forehead, ears, neck, hair) besides the border.
      int head = 0;
      for (auto k : mesh->kinds) head += k == VertexKind::kHead || k == VertexKind::kOuter;
      EXPECT_GE(head, 12) << name;
      int mouth = 0;
      for (std::size_t t = 0; t < mesh->triangles.size(); ++t) {
        if (!mesh->inner_mouth[t]) continue;
        ++mouth;
        for (int v : mesh->triangles[t]) EXPECT_TRUE(v >= 60 && v < 68);
      }
      EXPECT_GE(mouth, 4) << name << ": the parted lips' interior is its own triangles";
    }
  }
}

TEST(Mesh, StaysUnflippedUnderATalkingTurningHead) {
  const cv::Size out(1280, 720);
  const auto a = avatar::make_builtin_avatar("mask", 512).value();
  const auto neutral = framed_points(a, out, Framing::kPortrait);
  auto mesh = build_mesh(neutral, out).value();
  std::vector<cv::Point2f> targets;
  for (float deg : {-15.f, 0.f, 15.f}) {
    for (float open : {0.f, 15.f, 35.f}) {
      mesh_targets(mesh, test::rotate(test::open_mouth(neutral, open), deg, {25, -15}), targets);
      int flipped = 0;
      for (const auto& t : mesh.triangles) flipped += signed_area2(targets, t) <= 0;
      EXPECT_EQ(flipped, 0) << "roll " << deg << " mouth " << open;
    }
  }
}

TEST(Mesh, KeepsEveryLandmarkWhenTheMouthIsClosed) {
  const cv::Size out(640, 480);
  auto a = avatar::make_builtin_avatar("cartoon", 256).value();
  for (int k = 0; k < 3; ++k) a.landmarks.row(67 - k) = a.landmarks.row(61 + k);  // lips together
  auto mesh = build_mesh(framed_points(a, out, Framing::kPortrait), out);
  ASSERT_TRUE(mesh.ok()) << mesh.error().message;
  std::set<int> used;
  for (const auto& t : mesh->triangles) used.insert(t.begin(), t.end());
  for (int i = 0; i < 68; ++i) EXPECT_TRUE(used.count(i)) << "landmark " << i << " lost";
}

TEST(Mesh, RefusesNonFiniteOrCollapsedLandmarks) {
  avatar::Landmarks p = avatar::Landmarks::Constant(100.f);
  auto r = build_mesh(p, {640, 480});
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("span"), std::string::npos) << r.error().message;
  p(3, 0) = std::nanf("");
  r = build_mesh(p, {640, 480});
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("NaN"), std::string::npos) << r.error().message;
}

TEST(Mesh, SimilarityFitRecoversAKnownSimilarity) {
  const auto a = avatar::make_builtin_avatar("robot", 400).value();
  const auto moved = test::rotate(a.landmarks, 12, {7, -3});
  const Similarity s = fit_face_similarity(a.landmarks, moved);
  for (int i = 0; i < 68; ++i) {
    const float x = a.landmarks(i, 0), y = a.landmarks(i, 1);
    EXPECT_NEAR(s(0, 0) * x + s(0, 1) * y + s(0, 2), moved(i, 0), kSimilarityTolerance * 400);
    EXPECT_NEAR(s(1, 0) * x + s(1, 1) * y + s(1, 2), moved(i, 1), kSimilarityTolerance * 400);
  }
}

}  // namespace
}  // namespace guise::render
