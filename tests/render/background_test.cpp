#include "render/background.hpp"

#include <filesystem>
#include <fstream>
#include <tuple>

#include <unistd.h>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "render/avatar_renderer.hpp"
#include "render_support.hpp"

namespace guise::render {
namespace {

constexpr int kColourTolerance = 0;      // a flat colour is written exactly
constexpr double kFaceUnchangedMad = 0.5;  // grey levels inside the face: only the rim blends

struct Out {
  BufferPool pool;
  RenderedFrame frame;
  explicit Out(cv::Size s) : pool(s.width, s.height, CV_8UC3, 1), frame(*pool.acquire(), 0, 0) {}
};

std::unique_ptr<AvatarRenderer> renderer(const Background& bg = {}) {
  RenderOptions o;
  o.output = {640, 360};
  o.backend = Backend::kCpu;
  o.background_override = bg;
  return AvatarRenderer::create(o).value();
}

cv::Mat render_neutral(AvatarRenderer& r) {
  Out out({640, 360});
  EXPECT_TRUE(r.render(r.neutral_input(), nullptr, out.frame).ok());
  return out.frame.pixels().clone();
}

// The face's inner region (eyes to chin) in the output frame.
cv::Rect face_box(const AvatarRenderer& r) {
  const auto& p = r.neutral_target();
  cv::Rect2f b(cv::Point2f(p.col(0).minCoeff(), p.col(1).minCoeff()),
               cv::Point2f(p.col(0).maxCoeff(), p.col(1).maxCoeff()));
  const float shrink = 0.25f;
  return cv::Rect(cv::Rect2f(b.x + shrink * b.width, b.y + shrink * b.height,
                             (1 - 2 * shrink) * b.width, (1 - 2 * shrink) * b.height));
}

std::filesystem::path temp_dir() {
  auto d = std::filesystem::temp_directory_path() / ("guise-bg-" + std::to_string(::getpid()));
  std::filesystem::create_directories(d);
  return d;
}

TEST(Background, ParsesKeepColoursAndImages) {
  auto keep = parse_background("keep");
  ASSERT_TRUE(keep.ok());
  EXPECT_EQ(keep->mode, avatar::BackgroundMode::kKeep);
  auto green = parse_background("#00b140");
  ASSERT_TRUE(green.ok());
  EXPECT_EQ(green->mode, avatar::BackgroundMode::kColour);
  EXPECT_EQ(green->colour, cv::Scalar(0x40, 0xb1, 0x00));  // BGR

  auto bad = parse_background("#00b14");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().message.find("six hex digits"), std::string::npos);
  auto missing = parse_background("/nonexistent/bg.png");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.error().code, Errc::kNotFound);
  EXPECT_NE(missing.error().message.find("/nonexistent/bg.png"), std::string::npos);

  const auto dir = temp_dir();
  const auto junk = dir / "junk.png";
  std::ofstream(junk) << "not an image";
  auto corrupt = parse_background(junk.string());
  ASSERT_FALSE(corrupt.ok());
  EXPECT_EQ(corrupt.error().code, Errc::kCorrupt);
  EXPECT_NE(corrupt.error().message.find(junk.string()), std::string::npos);

  const auto img = dir / "bg.png";
  ASSERT_TRUE(cv::imwrite(img.string(), cv::Mat(20, 30, CV_8UC3, cv::Scalar(1, 2, 3))));
  auto image = parse_background(img.string());
  ASSERT_TRUE(image.ok());
  EXPECT_EQ(image->mode, avatar::BackgroundMode::kImage);
  EXPECT_EQ(image->image.size(), cv::Size(30, 20));
  std::filesystem::remove_all(dir);
}

TEST(Background, ColourReplacesEverythingBehindTheHeadAndNothingInTheFace) {
  const auto a = avatar::make_builtin_avatar("robot", 512).value();
  auto keep = renderer();
  ASSERT_TRUE(keep->set_avatar(a).ok());
  const cv::Mat original = render_neutral(*keep);

  const Background green = parse_background("#00b140").value();
  auto r = renderer(green);
  ASSERT_TRUE(r->set_avatar(a).ok());
  const cv::Mat replaced = render_neutral(*r);
  // The frame's corners are far from the head: exactly the colour.
  for (const cv::Point c : {cv::Point(0, 0), cv::Point(639, 0), cv::Point(0, 359), cv::Point(639, 359)}) {
    const cv::Vec3b px = replaced.at<cv::Vec3b>(c);
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(px[k], green.colour[k], kColourTolerance) << c;
  }
  const cv::Rect face = face_box(*r);
  EXPECT_LT(test::mad(replaced(face), original(face)), kFaceUnchangedMad);
  EXPECT_GT(cv::norm(replaced, original, cv::NORM_L1), 0.0);
}

TEST(Background, AlphaIsTheForegroundWhenTheAvatarHasOne) {
  auto a = avatar::make_builtin_avatar("cartoon", 512).value();
  cv::Mat bgra;
  cv::cvtColor(a.image, bgra, cv::COLOR_BGR2BGRA);
  // Transparent everywhere but a disc round the face.
  cv::Mat alpha(bgra.size(), CV_8UC1, cv::Scalar(0));
  const cv::Point2f c(a.landmarks.col(0).mean(), a.landmarks.col(1).mean());
  cv::circle(alpha, c, 120, cv::Scalar(255), cv::FILLED);
  cv::insertChannel(alpha, bgra, 3);
  a.image = bgra;
  const Background blue = parse_background("#0000ff").value();
  auto r = renderer(blue);
  ASSERT_TRUE(r->set_avatar(a).ok());
  const cv::Mat out = render_neutral(*r);
  const cv::Vec3b corner = out.at<cv::Vec3b>(0, 0);
  EXPECT_EQ(corner, cv::Vec3b(255, 0, 0));
  // Inside the disc the avatar shows, not the colour.
  const cv::Rect face = face_box(*r);
  EXPECT_GT(cv::norm(cv::mean(out(face)) - cv::Scalar(255, 0, 0, 0)), 50.0);
}

// A flat grey photo with nothing of a person in it, letterboxed into a frame twice as wide:
// its backdrop is the same grey dimmed, and darker the farther from the photo, never
// lighter. No mesh is needed: the all-background matte stands for the person.
TEST(Background, TheBackdropDarkensAwayFromThePhoto) {
  constexpr int kGrey = 128;
  constexpr int kMinDarkening = 10;  // levels from the photo's edge to the frame's (about 25)
  const cv::Mat image(100, 100, CV_8UC3, cv::Scalar(kGrey, kGrey, kGrey));
  const cv::Mat nobody(image.size(), CV_8UC1, cv::Scalar(0));
  const cv::Mat to_output = (cv::Mat_<double>(2, 3) << 2, 0, 100, 0, 2, 0);
  const cv::Mat out = compose_framed(image, nobody, to_output, {400, 200}, Mesh{},
                                     parse_background("blur").value());
  ASSERT_EQ(out.size(), cv::Size(400, 200));
  const int row = 100;
  const int at_edge = out.at<cv::Vec3b>(row, 100)[1], at_frame = out.at<cv::Vec3b>(row, 0)[1];
  EXPECT_LT(at_edge, kGrey) << "the backdrop is dimmed";
  EXPECT_LE(at_frame, at_edge - kMinDarkening);
  for (int x = 1; x <= 100; ++x) {
    EXPECT_GE(out.at<cv::Vec3b>(row, x)[1], out.at<cv::Vec3b>(row, x - 1)[1])
        << "lighter towards the photo, x " << x;
  }
  // The same on the right, and the photo's own middle is the backdrop at its brightest.
  EXPECT_LE(out.at<cv::Vec3b>(row, 399)[1], at_edge - kMinDarkening);
  EXPECT_GE(out.at<cv::Vec3b>(row, 200)[1], at_edge);
}

// The separable bicubic warp stands in for cv::warpAffine (INTER_CUBIC, edges replicated)
// at an avatar switch: the same picture within a grey level, on noise (the worst case for
// a cubic's overshoot) and on a smooth photo-like image, enlarged by various factors and
// shifted by fractions of a pixel, the frame reaching past the image on every side.
TEST(Background, SeparableCubicWarpIsOpenCVsWithinALevel) {
  constexpr int kMaxDifference = 1;           // grey levels
  constexpr double kMaxDifferingShare = 0.01;  // of the channel values (measured 0.03-0.27 %)
  cv::RNG rng(20261225);
  cv::Mat noise(150, 225, CV_8UC3);
  rng.fill(noise, cv::RNG::UNIFORM, 0, 256);
  cv::Mat smooth;
  cv::GaussianBlur(noise, smooth, cv::Size(0, 0), 3);
  cv::normalize(smooth, smooth, 0, 255, cv::NORM_MINMAX);
  const cv::Size frame(640, 360);
  for (const cv::Mat& image : {noise, smooth}) {
    for (const auto& [k, tx, ty] : {std::tuple{2.37, 13.3, -40.71}, std::tuple{3.1, -70.5, 2.25},
                                     std::tuple{1.04, 300.9, 150.02}, std::tuple{4.0, 0.0, 0.0}}) {
      const cv::Matx23d m(k, 0, tx, 0, k * 1.01, ty);
      cv::Mat want, got;
      cv::warpAffine(image, want, m, frame, cv::INTER_CUBIC, cv::BORDER_REPLICATE);
      warp_cubic_scale(image, m, frame, got);
      ASSERT_EQ(got.size(), frame);
      ASSERT_EQ(got.type(), CV_8UC3);
      cv::Mat diff;
      cv::absdiff(want, got, diff);
      double worst = 0;
      cv::minMaxLoc(diff.reshape(1), nullptr, &worst);
      const double differing =
          static_cast<double>(cv::countNonZero(diff.reshape(1))) / static_cast<double>(diff.total() * 3);
      EXPECT_LE(worst, kMaxDifference) << "scale " << k << ", shift " << tx << ", " << ty;
      EXPECT_LE(differing, kMaxDifferingShare) << "scale " << k << ", shift " << tx << ", " << ty;
    }
  }
}

TEST(Background, ChangesLiveAndKeepRestoresTheSameFrame) {
  const auto a = avatar::make_builtin_avatar("mask", 512).value();
  auto r = renderer();
  ASSERT_TRUE(r->set_avatar(a).ok());
  const cv::Mat before = render_neutral(*r);
  const auto dir = temp_dir();
  const auto img = dir / "bg.png";
  cv::Mat stripes(90, 160, CV_8UC3);
  for (int y = 0; y < stripes.rows; ++y) stripes.row(y).setTo(cv::Scalar(y * 2, 255 - y * 2, 128));
  ASSERT_TRUE(cv::imwrite(img.string(), stripes));
  r->set_background(parse_background(img.string()).value());
  const cv::Mat with_image = render_neutral(*r);
  // The top-left corner now shows the image's first row (scaled to cover the frame).
  const cv::Vec3b px = with_image.at<cv::Vec3b>(0, 0);
  EXPECT_NEAR(px[1], 255, 3);
  EXPECT_NEAR(px[2], 128, 3);
  r->set_background(parse_background("keep").value());
  const cv::Mat after = render_neutral(*r);
  EXPECT_EQ(cv::norm(before, after, cv::NORM_INF), 0.0);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace guise::render
