#include "render/gaze.hpp"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "render/avatar_renderer.hpp"
#include "render_support.hpp"

namespace guise::render {
namespace {

constexpr float kRelTolerance = 1e-4f;
constexpr float kShiftTolerancePx = 1.5f;
constexpr int kDarkLuma =
    60;  // the mask's pupils are (15,15,15); nothing else in its eyes is that dark
constexpr double kColourTolerance = 40;
constexpr double kRestTolerance = 24;  // grey levels: a photo's eye at rest

struct Out {
  BufferPool pool;
  RenderedFrame frame;
  explicit Out(cv::Size s) : pool(s.width, s.height, CV_8UC3, 1), frame(*pool.acquire(), 0, 0) {}
};

cv::Rect eye_box(const avatar::Landmarks& p, int e) {
  std::vector<cv::Point2f> pts;
  for (int k = 0; k < 6; ++k) pts.emplace_back(p(36 + 6 * e + k, 0), p(36 + 6 * e + k, 1));
  return cv::boundingRect(pts);
}

// Centroid and count of dark pixels inside \p box.
std::pair<cv::Point2f, int> dark_centroid(const cv::Mat& img, cv::Rect box) {
  cv::Mat grey;
  cv::cvtColor(img(box), grey, cv::COLOR_BGR2GRAY);
  cv::Point2f sum(0, 0);
  int n = 0;
  for (int y = 0; y < grey.rows; ++y)
    for (int x = 0; x < grey.cols; ++x)
      if (grey.at<uchar>(y, x) < kDarkLuma)
        sum += cv::Point2f(float(x + box.x), float(y + box.y)), ++n;
  return {n ? sum * (1.f / n) : sum, n};
}

std::unique_ptr<AvatarRenderer> renderer(const avatar::Avatar& a, GazeOptions gaze = {}) {
  RenderOptions o;
  o.backend = Backend::kCpu;
  o.gaze = gaze;
  auto r = AvatarRenderer::create(o).value();
  EXPECT_TRUE(r->set_avatar(a).ok());
  return r;
}

TEST(Gaze, RelativePupilPositionsRoundTrip) {
  const auto a = avatar::make_builtin_avatar("mask", 300).value();
  for (int e = 0; e < 2; ++e) {
    const cv::Point2f q(a.landmarks(36 + 6 * e, 0) + 3.f, a.landmarks(36 + 6 * e, 1) - 2.f);
    const cv::Point2f back = pupil_absolute(a.landmarks, e, pupil_relative(a.landmarks, e, q));
    EXPECT_NEAR(back.x, q.x, kRelTolerance * 300);
    EXPECT_NEAR(back.y, q.y, kRelTolerance * 300);
    // The built-in irises sit midway between the corners.
    const cv::Point2f rel = pupil_relative(a.landmarks, e, a.pupils[e].centre);
    EXPECT_NEAR(rel.x, 0, kRelTolerance);
    EXPECT_NEAR(rel.y, 0, kRelTolerance);
  }
}

TEST(Gaze, ThePupilFollowsTheUsersRelativePosition) {
  const auto a = avatar::make_builtin_avatar("mask", 512).value();
  auto r = renderer(a);
  Out out({1280, 720});
  RenderInput in = r->neutral_input();
  ASSERT_TRUE(r->render(in, nullptr, out.frame).ok());
  const auto& p = r->neutral_target();
  for (int e = 0; e < 2; ++e) {
    const cv::Rect box = eye_box(p, e);
    const auto [c0, n0] = dark_centroid(out.frame.pixels(), box);
    ASSERT_GT(n0, 10);
    const float d =
        std::hypot(p(39 + 6 * e, 0) - p(36 + 6 * e, 0), p(39 + 6 * e, 1) - p(36 + 6 * e, 1));
    for (float dx : {-0.12f, 0.12f}) {
      RenderInput look = in;
      look.pupil_rel[e].x += dx;
      ASSERT_TRUE(r->render(look, nullptr, out.frame).ok());
      const auto [c1, n1] = dark_centroid(out.frame.pixels(), box);
      EXPECT_NEAR(c1.x - c0.x, dx * d, kShiftTolerancePx) << "eye " << e;
      EXPECT_NEAR(c1.y, c0.y, kShiftTolerancePx);
      EXPECT_NEAR(n1, n0, n0 / 4) << "the pupil stays whole inside the lids";
    }
  }
}

TEST(Gaze, TheIrisIsClippedToTheEyelidsAndShadedAsTheyClose) {
  const auto a = avatar::make_builtin_avatar("mask", 512).value();
  auto r = renderer(a);
  Out out({1280, 720});
  RenderInput in = r->neutral_input();
  // Looking far to the side: the pupil must not spill over the lids onto the skin.
  in.pupil_rel[0].x = 0.45f;
  ASSERT_TRUE(r->render(in, nullptr, out.frame).ok());
  const cv::Rect box = eye_box(r->neutral_target(), 0);
  const cv::Rect around(box.x - 20, box.y - 20, box.width + 40, box.height + 40);
  cv::Mat skin = out.frame.pixels()(around).clone();
  cv::Mat inside(skin.size(), CV_8UC1, cv::Scalar(0));
  std::vector<cv::Point> lids;
  for (int k = 0; k < 6; ++k) {
    lids.emplace_back(cvRound(r->neutral_target()(36 + k, 0)) - around.x,
                      cvRound(r->neutral_target()(36 + k, 1)) - around.y);
  }
  cv::fillConvexPoly(inside, lids, cv::Scalar(255));
  cv::dilate(inside, inside, cv::Mat(), {-1, -1}, 2);
  skin.setTo(cv::Scalar(255, 255, 255), inside);
  EXPECT_EQ(dark_centroid(skin, cv::Rect(0, 0, skin.cols, skin.rows)).second, 0);
  // Half-closed lids darken iris and sclera.
  in = r->neutral_input();
  ASSERT_TRUE(r->render(in, nullptr, out.frame).ok());
  const double open = cv::mean(out.frame.pixels()(box))[0];
  in.eye_openness = {0.2f, 0.2f};
  ASSERT_TRUE(r->render(in, nullptr, out.frame).ok());
  EXPECT_LT(cv::mean(out.frame.pixels()(box))[0], open * 0.9);
  // Closed lids (upper on lower): no pupil at all.
  in = r->neutral_input();
  in.target(37, 1) = in.target(41, 1), in.target(38, 1) = in.target(40, 1);
  ASSERT_TRUE(r->render(in, nullptr, out.frame).ok());
  EXPECT_EQ(dark_centroid(out.frame.pixels(), box).second, 0);
}

TEST(Gaze, AvatarsWithoutPupilsGetIrisesInTheConfiguredColour) {
  auto a = avatar::make_builtin_avatar("cartoon", 512).value();
  a.has_pupils = false;
  GazeOptions g;
  g.iris_colour = cv::Scalar(200, 0, 200);  // magenta: nowhere in the cartoon
  auto r = renderer(a, g);
  Out out({1280, 720});
  RenderInput in = r->neutral_input();
  in.pupil_rel[1] = {0.1f, 0.02f};
  ASSERT_TRUE(r->render(in, nullptr, out.frame).ok());
  for (int e = 0; e < 2; ++e) {
    const cv::Rect box = eye_box(r->neutral_target(), e);
    int n = 0;
    for (int y = box.y; y < box.br().y; ++y)
      for (int x = box.x; x < box.br().x; ++x)
        n += cv::norm(cv::Vec3d(out.frame.pixels().at<cv::Vec3b>(y, x)) - cv::Vec3d(200, 0, 200)) <
             kColourTolerance;
    EXPECT_GT(n, 20) << "eye " << e;
  }
}

// Eye \p e's lid polygon (its six points), filled.
cv::Mat lid_mask(const avatar::Avatar& a, int e) {
  std::vector<cv::Point> lids;
  for (int k = 0; k < 6; ++k)
    lids.emplace_back(cvRound(a.landmarks(36 + 6 * e + k, 0)),
                      cvRound(a.landmarks(36 + 6 * e + k, 1)));
  cv::Mat mask(a.image.size(), CV_8UC1, cv::Scalar(0));
  cv::fillConvexPoly(mask, lids, cv::Scalar(255));
  return mask;
}

TEST(Gaze, IrisPartsHiddenByTheLidsAreFilledByCircularSymmetry) {
  // An avatar whose iris is half under the upper lid: a radial pattern (colour by radius).
  auto a = avatar::make_builtin_avatar("mask", 512).value();
  const float r0 = a.pupils[0].radius;
  for (int e = 0; e < 2; ++e) {
    a.pupils[e].centre.y -= 0.5f * r0;  // the top part is now under the lid
    const cv::Point2f c = a.pupils[e].centre;
    const cv::Mat mask = lid_mask(a, e);
    for (int y = 0; y < a.image.rows; ++y)
      for (int x = 0; x < a.image.cols; ++x) {
        const float rho = std::hypot(x - c.x, y - c.y);
        if (mask.at<uchar>(y, x) && rho < r0)
          a.image.at<cv::Vec3b>(y, x) =
              rho < r0 / 2 ? cv::Vec3b(20, 20, 20) : cv::Vec3b(180, 60, 20);
      }
  }
  auto r = renderer(a);
  Out out({1280, 720});
  RenderInput in = r->neutral_input();
  in.pupil_rel[0].y += 0.12f;  // look down: the formerly hidden top comes into view
  ASSERT_TRUE(r->render(in, nullptr, out.frame).ok());
  const cv::Point2f pos = pupil_absolute(in.target, 0, in.pupil_rel[0]);
  const float rr = r0 * static_cast<float>(r->framing().at<double>(0, 0));
  // A point in the (formerly hidden) upper outer ring shows the ring's colour.
  const cv::Vec3b ring =
      out.frame.pixels().at<cv::Vec3b>(cvRound(pos.y - 0.75f * rr), cvRound(pos.x));
  EXPECT_LT(cv::norm(cv::Vec3d(ring) - cv::Vec3d(180, 60, 20)), kColourTolerance) << ring;
  const cv::Vec3b centre = out.frame.pixels().at<cv::Vec3b>(cvRound(pos.y), cvRound(pos.x));
  EXPECT_LT(cv::norm(cv::Vec3d(centre) - cv::Vec3d(20, 20, 20)), kColourTolerance) << centre;
}

TEST(Gaze, APhotosEyeAtRestComesBackAsItWas) {
  // A photo's iris has a soft edge: the mask, blurred, with a grain no drawing has.
  avatar::Avatar photo = avatar::make_builtin_avatar("mask", 512).value();
  cv::GaussianBlur(photo.image, photo.image, cv::Size(7, 7), 2.0);
  for (int x = 0; x < photo.image.cols; ++x) {
    photo.image.at<cv::Vec3b>(0, x) = cv::Vec3b::all(static_cast<uchar>(x % 200));
  }
  ASSERT_FALSE(is_drawing(photo.image));
  ASSERT_TRUE(photo.has_pupils);
  auto r = renderer(photo);
  Out out({1280, 720});
  ASSERT_TRUE(r->render(r->neutral_input(), nullptr, out.frame).ok());
  for (int e = 0; e < 2; ++e) {
    SCOPED_TRACE(e == 0 ? "right eye" : "left eye");
    cv::Rect box = eye_box(r->neutral_target(), e);
    box = cv::Rect(box.x - 2, box.y - 2, box.width + 4, box.height + 4);
    cv::Mat d;
    cv::absdiff(out.frame.pixels()(box), r->framed_avatar()(box), d);
    cv::Mat grey;
    cv::cvtColor(d, grey, cv::COLOR_BGR2GRAY);
    double worst = 0;
    cv::minMaxLoc(grey, nullptr, &worst);
    // No ring of sclera fill round the iris, no light line along the lids: with the
    // drawings' tighter cut the iris' soft edge gives way to the fill over a pixel all
    // round (here 52 grey levels at worst, 2.0 on average; 12 and under 1 now).
    EXPECT_LT(worst, kRestTolerance) << "the largest difference in the eye";
    EXPECT_LT(cv::mean(grey)[0], 1.0);
  }
}

// Where a photo's iris moves away, the white of its eye shows, not the tone of its lids:
// most of a photo's eye beside the iris is lashes, lid shadow and skin (here 60 % of it),
// and their median made the fill a flat beige patch.
TEST(Gaze, WhereAPhotosIrisMovesAwayTheWhiteOfItsEyeShows) {
  avatar::Avatar photo = avatar::make_builtin_avatar("mask", 512).value();
  cv::GaussianBlur(photo.image, photo.image, cv::Size(7, 7), 2.0);
  const cv::Vec3b white(235, 238, 240), lid(70, 90, 120);
  for (int e = 0; e < 2; ++e) {
    const cv::Point2f c = photo.pupils[e].centre;
    const float r0 = photo.pupils[e].radius;
    const cv::Mat mask = lid_mask(photo, e);
    // The eye beside the iris: 40 % of it white, 60 % lid, in columns, so that any part
    // of it (however far inside the lids it is sampled) holds the same shares.
    for (int y = 0; y < photo.image.rows; ++y)
      for (int x = 0; x < photo.image.cols; ++x)
        if (mask.at<uchar>(y, x) && std::hypot(x - c.x, y - c.y) > r0)
          photo.image.at<cv::Vec3b>(y, x) = x % 5 < 2 ? white : lid;
  }
  for (int x = 0; x < photo.image.cols; ++x) {  // a grain no drawing has
    photo.image.at<cv::Vec3b>(0, x) = cv::Vec3b::all(static_cast<uchar>(x % 200));
  }
  ASSERT_FALSE(is_drawing(photo.image));
  auto r = renderer(photo);
  RenderInput in = r->neutral_input();
  const cv::Point2f rest = pupil_absolute(in.target, 0, in.pupil_rel[0]);
  in.pupil_rel[0].x += 0.3f;  // the iris moves away from where the photo has it
  Out out({1280, 720});
  ASSERT_TRUE(r->render(in, nullptr, out.frame).ok());
  const cv::Vec3b shown = out.frame.pixels().at<cv::Vec3b>(cvRound(rest.y), cvRound(rest.x));
  EXPECT_LT(cv::norm(cv::Vec3d(shown) - cv::Vec3d(white)), kColourTolerance) << shown;
}

}  // namespace
}  // namespace guise::render
