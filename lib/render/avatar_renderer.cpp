#include "render/avatar_renderer.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "render/access.hpp"
#include "render/gles_warper.hpp"

namespace guise::render {

namespace {

constexpr int kMinImageSide = 16;
constexpr int kMinOutputSide = 16, kMaxOutputSide = 8192;
constexpr float kLandmarkSlack = 1.0f;      // landmarks may lie this many image sizes outside it
constexpr float kTargetSlack = 2.0f;        // targets may lie this many frame sizes outside it
constexpr double kMinSampledInterior = 20;  // px^2 of the avatar's own mouth interior
constexpr double kMaxInteriorLuma = 90;     // the synthetic interior stays dark

}  // namespace

std::optional<Backend> parse_backend(std::string_view name) {
  if (name == "auto") return Backend::kAuto;
  if (name == "gles") return Backend::kGles;
  if (name == "cpu") return Backend::kCpu;
  return std::nullopt;
}

Result<cv::Mat> to_bgr8(const cv::Mat& image, const cv::Scalar& background, std::string_view what) {
  if (image.empty()) {
    return make_error(Errc::kInvalidArgument, fmt::format("avatar '{}' has an empty image", what));
  }
  cv::Mat img = image;
  if (img.depth() == CV_16U) {
    img.convertTo(img, CV_8U, 1.0 / 257);
  } else if (img.depth() != CV_8U) {
    return make_error(Errc::kUnsupported,
                      fmt::format("avatar '{}': image depth {} is not supported; save it as 8- or "
                                  "16-bit PNG or JPEG",
                                  what, img.depth()));
  }
  switch (img.channels()) {
    case 3:
      return img.clone();
    case 1: {
      cv::Mat out;
      cv::cvtColor(img, out, cv::COLOR_GRAY2BGR);
      return out;
    }
    case 4: {  // transparent parts show the background colour
      cv::Mat out(img.size(), CV_8UC3);
      for (int y = 0; y < img.rows; ++y) {
        const cv::Vec4b* s = img.ptr<cv::Vec4b>(y);
        cv::Vec3b* d = out.ptr<cv::Vec3b>(y);
        for (int x = 0; x < img.cols; ++x) {
          const float a = s[x][3] * (1.f / 255);
          for (int c = 0; c < 3; ++c) {
            d[x][c] = cv::saturate_cast<uchar>(s[x][c] * a + background[c] * (1 - a));
          }
        }
      }
      return out;
    }
    default:
      return make_error(Errc::kUnsupported,
                        fmt::format("avatar '{}': images with {} channels are not supported; use "
                                    "grey, BGR or BGRA",
                                    what, img.channels()));
  }
}

Result<std::unique_ptr<AvatarRenderer>> AvatarRenderer::create(const RenderOptions& options) {
  const cv::Size o = options.output;
  if (o.width < kMinOutputSide || o.height < kMinOutputSide || o.width > kMaxOutputSide ||
      o.height > kMaxOutputSide) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("render size {}x{} is outside {}..{} per side", o.width, o.height,
                                  kMinOutputSide, kMaxOutputSide));
  }
  std::unique_ptr<AvatarRenderer> r(new AvatarRenderer(options));
  if (options.backend != Backend::kCpu) {
    auto gles = GlesWarper::create(o, options.backend == Backend::kAuto);
    if (gles) {
      r->gles_ = std::move(*gles);
    } else if (options.backend == Backend::kGles) {
      return make_error(gles.error().code,
                        fmt::format("render.backend = gles: {}", gles.error().message));
    } else {
      spdlog::info("render.backend = auto: using the CPU renderer ({})", gles.error().message);
    }
  }
  return r;
}

AvatarRenderer::AvatarRenderer(const RenderOptions& options) : options_(options) {}
AvatarRenderer::~AvatarRenderer() = default;

std::string AvatarRenderer::backend_description() const {
  return gles_ ? fmt::format("gles ({})", gles_->renderer()) : std::string("cpu");
}

Result<void> AvatarRenderer::set_avatar(const avatar::Avatar& avatar) {
  auto bgr = to_bgr8(avatar.image, options_.background, avatar.name);
  if (!bgr) return bgr.error();
  const cv::Mat& img = *bgr;
  if (img.cols < kMinImageSide || img.rows < kMinImageSide || img.cols > options_.max_image_side ||
      img.rows > options_.max_image_side) {
    return make_error(
        Errc::kInvalidArgument,
        fmt::format("avatar '{}': image {}x{} is outside {}..{} pixels per side", avatar.name,
                    img.cols, img.rows, kMinImageSide, options_.max_image_side));
  }
  for (int i = 0; i < 68; ++i) {
    const float x = avatar.landmarks(i, 0), y = avatar.landmarks(i, 1);
    if (!std::isfinite(x) || !std::isfinite(y) || x < -kLandmarkSlack * img.cols ||
        y < -kLandmarkSlack * img.rows || x > (1 + kLandmarkSlack) * img.cols ||
        y > (1 + kLandmarkSlack) * img.rows) {
      return make_error(Errc::kInvalidArgument,
                        fmt::format("avatar '{}': landmark {} at ({}, {}) is not a point near the "
                                    "{}x{} image; re-annotate the avatar",
                                    avatar.name, i, x, y, img.cols, img.rows));
    }
  }
  cv::Mat m = framing_transform(avatar, options_.output, options_.framing);
  // Big avatars are first shrunk by area averaging: a bilinear warp alone would alias.
  const double kx = std::abs(m.at<double>(0, 0)), ky = std::abs(m.at<double>(1, 1));
  cv::Mat src = img;
  cv::Mat m_src = m.clone();
  if (kx < 1 || ky < 1) {
    const cv::Size small(std::max(1, cvRound(img.cols * std::min(1.0, kx))),
                         std::max(1, cvRound(img.rows * std::min(1.0, ky))));
    cv::resize(img, src, small, 0, 0, cv::INTER_AREA);
    const double sx = static_cast<double>(img.cols) / small.width,
                 sy = static_cast<double>(img.rows) / small.height;
    m_src.at<double>(0, 0) *= sx, m_src.at<double>(1, 0) *= sx;
    m_src.at<double>(0, 1) *= sy, m_src.at<double>(1, 1) *= sy;
  }
  cv::Mat framed;
  const int border =
      options_.framing == Framing::kLetterbox ? cv::BORDER_CONSTANT : cv::BORDER_REPLICATE;
  cv::warpAffine(src, framed, m_src, options_.output, cv::INTER_LINEAR, border,
                 options_.background);
  const Background background = options_.background_override.mode != avatar::BackgroundMode::kKeep
                                    ? options_.background_override
                                    : avatar_background(avatar);
  cv::Mat alpha;  // the avatar's own transparency, framed: its foreground when it has one
  if (background.mode != avatar::BackgroundMode::kKeep && avatar.image.channels() == 4) {
    cv::Mat a;
    cv::extractChannel(avatar.image, a, 3);
    if (a.depth() == CV_16U) a.convertTo(a, CV_8U, 1.0 / 257);
    if (a.depth() == CV_8U) {
      if (src.size() != a.size()) cv::resize(a, a, src.size(), 0, 0, cv::INTER_AREA);
      cv::warpAffine(a, alpha, m_src, options_.output, cv::INTER_LINEAR, border, cv::Scalar(0));
    }
  }

  const cv::Matx23d a(m.ptr<double>());
  avatar::Landmarks points;
  for (int i = 0; i < 68; ++i) {
    const double x = avatar.landmarks(i, 0), y = avatar.landmarks(i, 1);
    points(i, 0) = static_cast<float>(a(0, 0) * x + a(0, 1) * y + a(0, 2));
    points(i, 1) = static_cast<float>(a(1, 0) * x + a(1, 1) * y + a(1, 2));
  }
  const float scale =
      static_cast<float>(std::sqrt(std::abs(a(0, 0) * a(1, 1) - a(0, 1) * a(1, 0))));
  std::array<avatar::Pupil, 2> pupils;
  for (int e = 0; e < 2; ++e) {
    const cv::Point2f c = avatar.pupils[e].centre;
    pupils[e].centre = cv::Point2f(static_cast<float>(a(0, 0) * c.x + a(0, 1) * c.y + a(0, 2)),
                                   static_cast<float>(a(1, 0) * c.x + a(1, 1) * c.y + a(1, 2)));
    pupils[e].radius = avatar.pupils[e].radius * scale;
  }
  auto mesh = build_mesh(points, options_.output);
  if (!mesh) {
    return make_error(mesh.error().code,
                      fmt::format("avatar '{}': {}", avatar.name, mesh.error().message));
  }

  replace_background(framed, alpha, *mesh, background);

  // Commit: nothing below refuses the avatar.
  framing_ = m;
  framed_ = framed;
  texture_ = framed.clone();
  framed_points_ = points;
  mesh_ = std::move(*mesh);
  gaze_.prepare(texture_, framed_points_, pupils, avatar.has_pupils, options_.gaze);
  // The synthetic interior takes the avatar's own mouth colour where it shows one.
  interior_colour_ = options_.mouth_colour;
  if (inner_mouth_area(framed_points_) >= 2 * kMinSampledInterior) {
    std::vector<cv::Point> poly;
    for (int i = 60; i < 68; ++i)
      poly.emplace_back(cvRound(framed_points_(i, 0)), cvRound(framed_points_(i, 1)));
    cv::Mat mask(framed_.size(), CV_8UC1, cv::Scalar(0));
    cv::fillPoly(mask, std::vector<std::vector<cv::Point>>{poly}, cv::Scalar(255));
    cv::erode(mask, mask, cv::Mat());
    if (cv::countNonZero(mask) > 0) {
      const cv::Scalar mean = cv::mean(framed_, mask);
      const double luma = 0.114 * mean[0] + 0.587 * mean[1] + 0.299 * mean[2];
      interior_colour_ = luma > kMaxInteriorLuma ? mean * (kMaxInteriorLuma / luma) : mean;
    }
  }
  cpu_.set_mesh(mesh_, texture_);
  targets_.reserve(mesh_.vertices.size());
  mouth_scratch_.reserve({options_.output.width / 2, options_.output.height / 2});
  prepared_ = &avatar;
  prepared_pixels_ = avatar.image.data;
  prepared_name_ = avatar.name;
  reprepare_ = false;
  if (gles_) {
    if (auto r = gles_->set_mesh(mesh_, texture_); !r) {
      spdlog::warn("GLES upload failed, rendering on the CPU from now on: {}", r.error().message);
      gles_.reset();
      return r;
    }
  }
  return {};
}

avatar::Landmarks AvatarRenderer::to_output(const avatar::Landmarks& p) const {
  avatar::Landmarks q = p;
  if (framing_.empty()) return q;
  const cv::Matx23d a(framing_.ptr<double>());
  for (int i = 0; i < 68; ++i) {
    const double x = p(i, 0), y = p(i, 1);
    q(i, 0) = static_cast<float>(a(0, 0) * x + a(0, 1) * y + a(0, 2));
    q(i, 1) = static_cast<float>(a(1, 0) * x + a(1, 1) * y + a(1, 2));
  }
  return q;
}

void AvatarRenderer::set_background(const Background& background) {
  options_.background_override = background;
  reprepare_ = true;
}

RenderInput AvatarRenderer::neutral_input() const {
  RenderInput in;
  in.avatar = prepared_;
  in.target = framed_points_;
  in.pupil_rel = gaze_.neutral_pupil_rel();
  return in;
}

Result<void> AvatarRenderer::check_input(const RenderInput& input) const {
  if (!input.target.allFinite()) {
    return make_error(Errc::kInvalidArgument, "render target contains NaN or infinity");
  }
  const float w = static_cast<float>(options_.output.width),
              h = static_cast<float>(options_.output.height);
  for (int i = 0; i < 68; ++i) {
    const float x = input.target(i, 0), y = input.target(i, 1);
    if (x < -kTargetSlack * w || y < -kTargetSlack * h || x > (1 + kTargetSlack) * w ||
        y > (1 + kTargetSlack) * h) {
      return make_error(Errc::kInvalidArgument,
                        fmt::format("render target point {} at ({}, {}) is far outside the {}x{} "
                                    "frame",
                                    i, x, y, options_.output.width, options_.output.height));
    }
  }
  return {};
}

Result<void> AvatarRenderer::render(const RenderInput& input, const OralCavityInput* oral,
                                    RenderedFrame& out) {
  last_user_mouth_ = false;
  if (!out || out.pixels().size() != options_.output || out.pixels().type() != CV_8UC3) {
    return make_error(Errc::kInternal, fmt::format("render: the output frame must be {}x{} BGR",
                                                   options_.output.width, options_.output.height));
  }
  if (input.avatar == nullptr) return make_error(Errc::kInvalidArgument, "render: no avatar given");
  if (input.avatar != prepared_ || input.avatar->image.data != prepared_pixels_ ||
      input.avatar->name != prepared_name_ || reprepare_) {
    if (auto r = set_avatar(*input.avatar); !r) return r;
  }
  cv::Mat& px = out.mutable_pixels(RenderAccess::key());
  if (auto r = check_input(input); !r) {
    framed_.copyTo(px);  // never a torn frame: the neutral avatar
    return r;
  }
  mesh_targets(mesh_, input.target, targets_);
  if (gles_) {
    if (auto r = gles_->warp(targets_, px); !r) {
      framed_.copyTo(px);
      return r;
    }
  } else {
    cpu_.warp(targets_, px);
  }
  gaze_.paint(px, input.target, input.pupil_rel, input.eye_openness);
  paint_synthetic_mouth(px, input.target, interior_colour_, input.mouth_openness, mouth_scratch_);
  if (options_.mouth == MouthMode::kUser && oral != nullptr && oral->camera != nullptr) {
    // A camera frame that cannot be used leaves the synthetic interior in place.
    auto r = composite_oral_cavity(out, *oral->camera, oral->user_points, input.target,
                                   oral->confidence, options_.oral, mouth_scratch_);
    last_user_mouth_ = r.ok() && *r;
  }
  return {};
}

}  // namespace guise::render
