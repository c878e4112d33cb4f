#include "render/avatar_renderer.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <optional>
#include <opencv2/core/hal/intrin.hpp>
#include <opencv2/imgproc.hpp>

#include "core/option_check.hpp"
#include "core/pixel_format.hpp"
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

double luma_of(const cv::Scalar& bgr) { return 0.114 * bgr[0] + 0.587 * bgr[1] + 0.299 * bgr[2]; }

cv::Mat polygon_mask(cv::Size size, const avatar::Landmarks& p, PointRange points) {
  std::vector<cv::Point> poly;
  for (int i = points.first; i < points.end(); ++i) poly.emplace_back(cvRound(p(i, 0)), cvRound(p(i, 1)));
  cv::Mat mask(size, CV_8UC1, cv::Scalar(0));
  cv::fillPoly(mask, std::vector<std::vector<cv::Point>>{poly}, cv::Scalar(255));
  return mask;
}

// The mean colour of the avatar's own mouth interior, if its picture shows one.
std::optional<cv::Scalar> own_interior(const cv::Mat& framed, const avatar::Landmarks& p) {
  if (inner_mouth_area(p) < 2 * kMinSampledInterior) return std::nullopt;
  cv::Mat mask = polygon_mask(framed.size(), p, landmark::kInnerLips);
  cv::erode(mask, mask, cv::Mat());
  if (cv::countNonZero(mask) == 0) return std::nullopt;
  return cv::mean(framed, mask);
}

// Whether the avatar's picture shows its teeth: an inside brighter than a throat is.
bool shows_teeth(const cv::Mat& framed, const avatar::Landmarks& p) {
  const auto inside = own_interior(framed, p);
  return inside && luma_of(*inside) > kMaxInteriorLuma;
}

// The synthetic interior's colour: the avatar's own dark mouth interior where it shows
// one; else (closed lips, or teeth, which paint_own_teeth() keeps) its lips darkened to
// \p fallback's brightness, so a grey photo gets a grey interior, a colour photo a dark
// tone of its own lips and a blue-lipped cartoon a dark blue one; else \p fallback.
cv::Scalar interior_colour(const cv::Mat& framed, const avatar::Landmarks& p,
                           const cv::Scalar& fallback) {
  if (const auto inside = own_interior(framed, p); inside && luma_of(*inside) <= kMaxInteriorLuma) {
    return *inside;
  }
  cv::Mat lips = polygon_mask(framed.size(), p, landmark::kOuterLips);
  lips.setTo(0, polygon_mask(framed.size(), p, landmark::kInnerLips));
  cv::erode(lips, lips, cv::Mat());
  if (cv::countNonZero(lips) > 0) {
    const cv::Scalar mean = cv::mean(framed, lips);
    const double luma = luma_of(mean);
    if (luma > 1.0) return mean * (luma_of(fallback) / luma);
  }
  return fallback;
}
// Eyes and mouth are composited inside the target landmarks' box; anti-aliased edges and
// the iris sprite stay within this margin of it.
constexpr int kFaceMarginPx = 8;

// Whether the GLES shader packs YUYV: on llvmpipe the extra pass costs more than the CPU
// conversion it replaces (docs/rendering.md), on a GPU it is nearly free.
bool shader_yuyv(YuyvConversion mode, const GlesWarper* gles) {
  if (gles == nullptr || mode == YuyvConversion::kCpu) return false;
  return mode == YuyvConversion::kShader || !gles->software();
}

// rows/columns of \p r widened to 2x2 blocks (YUYV pairs columns, bgr_to_yuyv's I420 step
// pairs rows), inside \p frame.
cv::Rect even_blocks(cv::Rect r, cv::Size frame) {
  const int x0 = r.x & ~1, y0 = r.y & ~1;
  const int x1 = (r.x + r.width + 1) & ~1, y1 = (r.y + r.height + 1) & ~1;
  return cv::Rect(x0, y0, x1 - x0, y1 - y0) & cv::Rect(cv::Point(0, 0), frame);
}

// bgr_to_yuyv() of the block-aligned part \p r of \p bgr, written into the full-frame
// YUYV \p out. OpenCV's I420 takes each 2x2 block's chroma from its own pixels, so the
// bytes equal those of the whole-frame conversion.
void convert_part(const cv::Mat& bgr, cv::Rect r, std::uint8_t* out, cv::Mat& scratch) {
  if (r.empty()) return;
  // A header over the grow-only scratch (set_avatar sized it for the whole frame), so a
  // region of a new size allocates nothing.
  const std::size_t need = static_cast<std::size_t>(r.area()) * 3 / 2;
  if (!scratch.isContinuous() || scratch.total() * scratch.elemSize() < need) {
    scratch.create(bgr.rows * 3 / 2, bgr.cols, CV_8UC1);
  }
  cv::Mat i420(r.height * 3 / 2, r.width, CV_8UC1, scratch.data);
  cv::cvtColor(bgr(r), i420, cv::COLOR_BGR2YUV_I420);
  const std::uint8_t* y_plane = i420.ptr<std::uint8_t>(0);
  const std::uint8_t* u_plane = y_plane + static_cast<std::size_t>(r.width) * r.height;
  const std::uint8_t* v_plane = u_plane + static_cast<std::size_t>(r.width / 2) * (r.height / 2);
  const std::size_t stride = static_cast<std::size_t>(bgr.cols) * 2;
  for (int row = 0; row < r.height; ++row) {
    const std::uint8_t* y = y_plane + static_cast<std::size_t>(row) * r.width;
    const std::uint8_t* u = u_plane + static_cast<std::size_t>(row / 2) * (r.width / 2);
    const std::uint8_t* v = v_plane + static_cast<std::size_t>(row / 2) * (r.width / 2);
    std::uint8_t* d = out + (r.y + row) * stride + static_cast<std::size_t>(r.x) * 2;
    int x = 0;
#if CV_SIMD
    constexpr int lanes = cv::v_uint8::nlanes;  // pairs of pixels per step
    for (; x + lanes <= r.width / 2; x += lanes) {
      cv::v_uint8 y0, y1;
      cv::v_load_deinterleave(y + 2 * x, y0, y1);
      cv::v_store_interleave(d + 4 * x, y0, cv::vx_load(u + x), y1, cv::vx_load(v + x));
    }
#endif
    for (; x < r.width / 2; ++x) {
      d[4 * x + 0] = y[2 * x];
      d[4 * x + 1] = u[x];
      d[4 * x + 2] = y[2 * x + 1];
      d[4 * x + 3] = v[x];
    }
  }
}

}  // namespace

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
  if (auto ok = options.validate(); !ok) return ok.error();
  const cv::Size o = options.output;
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
  if (!(options.texture_weight >= 0.f && options.texture_weight <= 1.f)) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("render.texture_weight {} is outside 0..1", options.texture_weight));
  }
  // The pass itself is switched on by the first convert_yuyv(): nobody else reads it.
  r->yuyv_shader_ = shader_yuyv(options.yuyv, r->gles_.get()) && o.width % 2 == 0;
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
  for (int i = 0; i < kNumPoints; ++i) {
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
  const Background background = options_.background_override.from_avatar
                                    ? avatar_background(avatar)
                                    : options_.background_override;
  // The person: the avatar's matte, else its image's own transparency, at the size of src.
  cv::Mat matte;
  if (!avatar.matte.empty() && avatar.matte.type() == CV_8UC1) {
    matte = avatar.matte;  // resized to src below if it was made for another size
  } else if (avatar.image.channels() == 4) {
    cv::extractChannel(avatar.image, matte, 3);
    if (matte.depth() == CV_16U) matte.convertTo(matte, CV_8U, 1.0 / 257);
    if (matte.depth() != CV_8U) matte.release();
  }
  if (!matte.empty() && matte.size() != src.size()) {
    cv::resize(matte, matte, src.size(), 0, 0, cv::INTER_AREA);
  }

  const cv::Matx23d a(m.ptr<double>());
  avatar::Landmarks points;
  for (int i = 0; i < kNumPoints; ++i) {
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

  cv::Mat framed = compose_framed(src, matte, m_src, options_.output, *mesh, background);
  // A drawing keeps its hard-edged mouth (its style); a photo's fades in under the lips.
  OralCavityOptions oral = options_.oral;
  const bool drawing = is_drawing(src);
  if (drawing) oral.feather = 0;

  // Commit: nothing below refuses the avatar.
  oral_ = oral;
  photo_ = !drawing;
  framing_ = m;
  framed_ = framed;
  texture_ = framed.clone();
  framed_points_ = points;
  mesh_ = std::move(*mesh);
  gaze_.prepare(texture_, framed_points_, pupils, avatar.has_pupils, options_.gaze, photo_);
  interior_colour_ = interior_colour(framed_, framed_points_, options_.mouth_colour);
  own_teeth_ = shows_teeth(framed_, framed_points_);
  cpu_.set_mesh(mesh_, texture_);
  textured_ = texture_.clone();
  if (options_.texture) {
    texture_synth_.prepare(*options_.texture, framed_points_, options_.output);
  } else {
    texture_synth_ = TextureSynth();
  }
  last_textured_ = gles_textured_ = false;
  yuyv_static_.resize(frame_bytes(PixelFormat::kYuyv, texture_.cols, texture_.rows));
  bgr_to_yuyv(texture_, yuyv_static_, yuyv_scratch_);
  changed_ = {};
  last_out_ = nullptr;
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
  for (int i = 0; i < kNumPoints; ++i) {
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
  for (int i = 0; i < kNumPoints; ++i) {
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
  last_out_ = nullptr;
  changed_ = {};
  gles_yuyv_ready_ = false;
  if (auto r = check_input(input); !r) {
    framed_.copyTo(px);  // never a torn frame: the neutral avatar
    return r;
  }
  mesh_targets(mesh_, input.target, targets_);
  {
    const float x0 = input.target.col(0).minCoeff(), x1 = input.target.col(0).maxCoeff();
    const float y0 = input.target.col(1).minCoeff(), y1 = input.target.col(1).maxCoeff();
    face_box_ = cv::Rect(cvFloor(x0) - kFaceMarginPx, cvFloor(y0) - kFaceMarginPx,
                         cvCeil(x1 - x0) + 2 * kFaceMarginPx + 1,
                         cvCeil(y1 - y0) + 2 * kFaceMarginPx + 1) &
                cv::Rect(cv::Point(0, 0), options_.output);
  }
  // §VI-A, eq. 17: the expression's texture change, added to the texture the warp samples.
  last_textured_ = texture_synth_.apply(input.target, options_.texture_weight, texture_, textured_);
  if (gles_) {
    Result<void> r;
    if (last_textured_) {
      r = gles_->update_texture(textured_, texture_synth_.box());
      gles_textured_ = true;
    } else if (gles_textured_) {
      r = gles_->update_texture(texture_, texture_synth_.box());
      gles_textured_ = false;
    }
    if (r) r = gles_->warp(targets_, px);
    if (!r) {
      framed_.copyTo(px);
      return r;
    }
    gles_yuyv_ready_ = gles_->yuyv_pass();
    changed_ = cv::Rect(cv::Point(0, 0), options_.output);
  } else {
    if (last_textured_) {
      cpu_.warp(targets_, textured_, texture_synth_.box(), px);
    } else {
      cpu_.warp(targets_, px);
    }
    const cv::Rect region = cpu_.last_region();
    changed_ = region.empty() ? face_box_ : (region | face_box_);
  }
  last_out_ = px.data;
  gaze_.paint(px, input.target, input.pupil_rel, input.eye_openness);
  paint_synthetic_mouth(px, input.target, interior_colour_, input.mouth_openness, oral_.feather,
                        mouth_scratch_);
  if (options_.mouth == MouthMode::kUser && oral != nullptr && oral->camera != nullptr) {
    // A camera frame that cannot be used leaves the synthetic interior in place.
    auto r = composite_oral_cavity(out, *oral->camera, oral->user_points, input.target,
                                   oral->confidence, interior_colour_, oral_, mouth_scratch_);
    last_user_mouth_ = r.ok() && *r;
  }
  if (own_teeth_) paint_own_teeth(px, framed_, framed_points_, input.target, mouth_scratch_);
  return {};
}

Result<void> AvatarRenderer::set_texture_weight(float weight) {
  if (!(weight >= 0.f && weight <= 1.f)) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("texture_weight {} is outside 0..1 (0 switches the texture "
                                  "basis off)",
                                  weight));
  }
  options_.texture_weight = weight;
  return {};
}

void AvatarRenderer::attach_yuyv(RenderedFrame& frame, BufferPool::Ref bytes) {
  if (!frame || !bytes) return;
  const cv::Mat& m = bytes.mat();
  if (m.rows != frame.height() || m.cols != frame.width() || m.type() != CV_8UC2 ||
      !m.isContinuous()) {
    return;
  }
  convert_yuyv(frame, std::span<std::uint8_t>(m.data, m.total() * m.elemSize()));
  frame.attach_yuyv(RenderAccess::key(), std::move(bytes));
}

void AvatarRenderer::convert_yuyv(const RenderedFrame& frame, std::span<std::uint8_t> out) {
  const cv::Mat& bgr = frame.pixels();
  const bool last = bgr.data != nullptr && bgr.data == last_out_ && bgr.size() == options_.output &&
                    bgr.cols % 2 == 0 && bgr.rows % 2 == 0 &&
                    out.size() >= frame_bytes(PixelFormat::kYuyv, bgr.cols, bgr.rows);
  last_yuyv_shader_ = false;
  if (gles_ && yuyv_shader_ && !gles_->yuyv_pass()) {
    // From the next frame on; this one is converted on the CPU.
    if (auto y = gles_->set_yuyv_pass(true); !y) {
      spdlog::warn("GLES YUYV pass unavailable, converting on the CPU: {}", y.error().message);
      yuyv_shader_ = false;
    }
  }
  if (last && gles_ && gles_yuyv_ready_) {
    gles_yuyv_ready_ = false;
    if (gles_->fetch_yuyv(out)) {
      last_yuyv_shader_ = true;
      // The eyes and mouth were composited on the CPU after the GPU's pass.
      convert_part(bgr, even_blocks(face_box_, bgr.size()), out.data(), yuyv_scratch_);
      return;
    }
  }
  if (!last || gles_ || yuyv_static_.size() < frame_bytes(PixelFormat::kYuyv, bgr.cols, bgr.rows)) {
    bgr_to_yuyv(bgr, out, yuyv_scratch_);
    return;
  }
  // The CPU warp wrote the neutral texture outside changed_: its YUYV is cached.
  const cv::Rect r = even_blocks(changed_, bgr.size());
  const std::size_t stride = static_cast<std::size_t>(bgr.cols) * 2;
  const std::uint8_t* s = yuyv_static_.data();
  std::uint8_t* d = out.data();
  for (int y = 0; y < bgr.rows; ++y) {
    const std::size_t o = y * stride;
    if (r.empty() || y < r.y || y >= r.y + r.height) {
      std::memcpy(d + o, s + o, stride);
    } else {
      const std::size_t left = static_cast<std::size_t>(r.x) * 2, right = static_cast<std::size_t>(r.x + r.width) * 2;
      std::memcpy(d + o, s + o, left);
      std::memcpy(d + o + right, s + o + right, stride - right);
    }
  }
  convert_part(bgr, r, d, yuyv_scratch_);
}

Result<void> RenderOptions::validate() const {
  return OptionCheck("render options")
      .require(output.width >= kMinOutputSide && output.height >= kMinOutputSide &&
                   output.width <= kMaxOutputSide && output.height <= kMaxOutputSide,
               fmt::format("render size {}x{} is outside {}..{} per side", output.width,
                           output.height, kMinOutputSide, kMaxOutputSide))
      .require(mode_name(kFramings, framing).size() > 0, "framing holds no valid value")
      .require(mode_name(kMouthModes, mouth).size() > 0, "mouth holds no valid value")
      .in_range("max_image_side", max_image_side, kMinImageSide, 65536)
      .in_range("texture_weight", texture_weight, 0, 1)
      .nested(oral.validate())
      .nested(gaze.validate())
      .result();
}

}  // namespace guise::render
