#include "render/background.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <vector>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace guise::render {

namespace {
// Feather of the head mask, as a fraction of the head ring's height: wide enough to hide
// the polygon's corners, narrow enough that the new background reaches the hair.
constexpr double kFeather = 0.04;
constexpr int kMaskShrink = 4;  // the feather is blurred at 1/4 resolution (cheap, smooth)
// The backdrop is made at 1/8 of the output: it is blurred so much that more would only cost.
constexpr int kBackdropShrink = 8;
// Its blur (sigma) as a fraction of the output's longer side: out of focus, like the
// background of a portrait taken with an open lens, so no edge or streak reads in it.
constexpr double kBackdropBlur = 0.06;
// Its brightness and contrast relative to the photo's: the person stands out, the
// backdrop recedes (a hazy, dimmer version of the photo's own background).
constexpr double kBackdropLevel = 0.75;
constexpr double kBackdropContrast = 0.5;
// And it darkens with distance from the photo, by up to kVignette, reaching 63 % of that at
// kVignetteReach of the output's shorter side: the light falls on the person. It also keeps
// the backdrop from running flat along a photo edge, where the mirror makes it symmetric.
constexpr double kVignette = 0.3;
constexpr double kVignetteReach = 0.25;
// The person is filled in from the background around it with a blur of this sigma, as a
// fraction of the image's longer side.
constexpr double kFillBlur = 0.06;
// The photo's edges inside the frame fade into the backdrop over this fraction of the
// output's shorter side.
constexpr double kEdgeFeather = 0.04;
// What touches the image's border (shoulders cut by the photo's bottom edge) is kept in
// the backdrop over this fraction of the image's longer side, so the backdrop continues it.
constexpr double kBorderBand = 0.04;
// A border within this many levels of one colour is flat (the built-ins' drawn ground).
constexpr int kFlatBorder = 2;
// Pixels of the image an output pixel may sample past its edge and still count as
// covered: the framing transforms map pixel edges, not centres, so the last output pixel
// may sample up to one image pixel beyond the last centre (a replicated pixel, no streak).
constexpr double kCoverSlack = 1.0;

bool parse_hex_colour(std::string_view s, cv::Scalar& bgr) {
  if (s.size() != 7 || s[0] != '#') return false;
  unsigned v = 0;
  for (char c : s.substr(1)) {
    const int d = c >= '0' && c <= '9'   ? c - '0'
                  : c >= 'a' && c <= 'f' ? c - 'a' + 10
                  : c >= 'A' && c <= 'F' ? c - 'A' + 10
                                         : -1;
    if (d < 0) return false;
    v = v * 16 + static_cast<unsigned>(d);
  }
  bgr = cv::Scalar(v & 0xff, (v >> 8) & 0xff, (v >> 16) & 0xff);
  return true;
}

// \p image scaled to cover \p size (the short side fits, the long side is cropped centred).
cv::Mat cover(const cv::Mat& image, cv::Size size) {
  const double k = std::max(static_cast<double>(size.width) / image.cols,
                            static_cast<double>(size.height) / image.rows);
  const cv::Matx23d m(k, 0, (size.width - k * image.cols) / 2, 0, k,
                      (size.height - k * image.rows) / 2);
  cv::Mat out;
  cv::warpAffine(image, out, m, size, k < 1 ? cv::INTER_AREA : cv::INTER_LINEAR,
                 cv::BORDER_REPLICATE);
  return out;
}

cv::Mat head_mask(const Mesh& mesh, cv::Size size) {
  std::vector<cv::Point2f> pts;
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    const bool outline = i < 27;  // jaw and brows
    if (outline || mesh.kinds[i] == VertexKind::kHead) pts.push_back(mesh.vertices[i]);
  }
  std::vector<cv::Point2f> hull;
  cv::convexHull(pts, hull);
  const cv::Rect2f box = cv::boundingRect(hull);
  const cv::Size small((size.width + kMaskShrink - 1) / kMaskShrink,
                       (size.height + kMaskShrink - 1) / kMaskShrink);
  std::vector<cv::Point> poly;
  for (const auto& p : hull) {
    poly.emplace_back(cvRound(p.x / kMaskShrink), cvRound(p.y / kMaskShrink));
  }
  cv::Mat m(small, CV_8UC1, cv::Scalar(0));
  cv::fillConvexPoly(m, poly, cv::Scalar(255), cv::LINE_AA);
  const double sigma = std::max(1.0, kFeather * box.height / kMaskShrink);
  cv::GaussianBlur(m, m, cv::Size(0, 0), sigma);
  cv::Mat full;
  cv::resize(m, full, size, 0, 0, cv::INTER_LINEAR);
  return full;
}

// \p m with its output scaled by 1/\p shrink and moved by \p pad pixels.
cv::Matx23d scaled(const cv::Matx23d& m, double shrink, double pad) {
  cv::Matx23d s = m * (1.0 / shrink);
  // Pixel centres: output pixel k of the shrunk frame covers full-frame pixels around
  // (k + 0.5) * shrink - 0.5.
  s(0, 2) = (m(0, 2) + 0.5) / shrink - 0.5 + pad;
  s(1, 2) = (m(1, 2) + 0.5) / shrink - 0.5 + pad;
  return s;
}

// Where the photo lies in the output (framing transforms are scale and translation): its
// outer pixel edges.
cv::Rect2d photo_rect(cv::Size image, const cv::Matx23d& m) {
  const cv::Point2d a(m(0, 0) * -0.5 + m(0, 1) * -0.5 + m(0, 2),
                      m(1, 0) * -0.5 + m(1, 1) * -0.5 + m(1, 2));
  const cv::Point2d b(m(0, 0) * (image.width - 0.5) + m(0, 1) * (image.height - 0.5) + m(0, 2),
                      m(1, 0) * (image.width - 0.5) + m(1, 1) * (image.height - 0.5) + m(1, 2));
  return cv::Rect2d(cv::Point2d(std::min(a.x, b.x), std::min(a.y, b.y)),
                    cv::Point2d(std::max(a.x, b.x), std::max(a.y, b.y)));
}

bool flat_ground(const cv::Mat& image) {
  if (image.empty() || image.type() != CV_8UC3) return false;
  const cv::Vec3b ref = image.at<cv::Vec3b>(0, 0);
  auto near = [&](const cv::Vec3b& p) {
    for (int c = 0; c < 3; ++c) {
      if (std::abs(p[c] - ref[c]) > kFlatBorder) return false;
    }
    return true;
  };
  for (int x = 0; x < image.cols; ++x) {
    if (!near(image.at<cv::Vec3b>(0, x)) || !near(image.at<cv::Vec3b>(image.rows - 1, x))) return false;
  }
  for (int y = 0; y < image.rows; ++y) {
    if (!near(image.at<cv::Vec3b>(y, 0)) || !near(image.at<cv::Vec3b>(y, image.cols - 1))) return false;
  }
  return true;
}

double smoothstep(double t) {
  t = std::clamp(t, 0.0, 1.0);
  return t * t * (3 - 2 * t);
}

// Where the photo lies in the output, 255 inside, fading to 0 over kEdgeFeather at its
// edges inside the frame. The frame's own edge is no edge of the photo: the mask is made on
// a padded canvas, and an image edge on or past the frame's edge runs on to the canvas'.
cv::Mat feathered_coverage(cv::Size image, const cv::Matx23d& m, cv::Size output) {
  const double feather = std::max(2.0, kEdgeFeather * std::min(output.width, output.height));
  const double q = kMaskShrink;
  const int pad = static_cast<int>(std::ceil(3 * feather / q)) + 2;
  const cv::Size small(static_cast<int>(std::ceil(output.width / q)) + 2 * pad,
                       static_cast<int>(std::ceil(output.height / q)) + 2 * pad);
  const cv::Rect2d r = photo_rect(image, scaled(m, q, pad));
  // Inset by the feather's half, blurred by a third of it: 0 at the photo's edge.
  const double inset = 0.5 * feather / q;
  const double fx0 = pad - 0.5 + 1.0 / q, fy0 = pad - 0.5 + 1.0 / q;  // the frame's edges
  const double fx1 = output.width / q + pad - 0.5 - 1.0 / q;
  const double fy1 = output.height / q + pad - 0.5 - 1.0 / q;
  const cv::Point p0(r.x <= fx0 ? 0 : cvRound(r.x + inset), r.y <= fy0 ? 0 : cvRound(r.y + inset));
  const cv::Point p1(r.x + r.width >= fx1 ? small.width : cvRound(r.x + r.width - inset),
                     r.y + r.height >= fy1 ? small.height : cvRound(r.y + r.height - inset));
  cv::Mat c(small, CV_8UC1, cv::Scalar(0));
  if (p1.x > p0.x && p1.y > p0.y) {
    cv::rectangle(c, cv::Rect(p0, p1) & cv::Rect(cv::Point(0, 0), small), cv::Scalar(255),
                  cv::FILLED);
  }
  cv::GaussianBlur(c, c, cv::Size(0, 0), std::max(0.5, feather / q / 3));
  cv::Mat full;
  cv::resize(c(cv::Rect(pad, pad, small.width - 2 * pad, small.height - 2 * pad)), full, output,
             0, 0, cv::INTER_LINEAR);
  return full;
}

// The photo's own background for the whole frame: the person (\p matte) filled in from
// the background around it (except near the image's border, where what touches the edge
// is kept so the backdrop continues it), mirrored outwards past the image's edges,
// blurred and dimmed (contrast and brightness). Made
// at 1/kBackdropShrink of the output; smooth enough to upscale.
cv::Mat backdrop(const cv::Mat& image, const cv::Mat& matte, const cv::Matx23d& m,
                 cv::Size output) {
  const double q = kBackdropShrink;
  const cv::Size small(static_cast<int>(std::ceil(output.width / q)),
                       static_cast<int>(std::ceil(output.height / q)));
  // The image at about the backdrop's scale.
  const double k = std::min(1.0, std::sqrt(std::abs(m(0, 0) * m(1, 1) - m(0, 1) * m(1, 0))) / q);
  const cv::Size isz(std::max(2, cvRound(image.cols * k)), std::max(2, cvRound(image.rows * k)));
  cv::Mat img, w;
  cv::resize(image, img, isz, 0, 0, cv::INTER_AREA);
  img.convertTo(img, CV_32FC3);
  if (matte.empty()) {
    w = cv::Mat(isz, CV_32FC1, cv::Scalar(1));
  } else {
    cv::resize(matte, w, isz, 0, 0, cv::INTER_AREA);
    w.convertTo(w, CV_32FC1, -1.0 / 255, 1.0);  // background weight
    cv::threshold(w, w, 0.5, 1.0, cv::THRESH_BINARY);
    const double band = kBorderBand * std::max(isz.width, isz.height);
    for (int y = 0; y < isz.height; ++y) {
      auto* row = w.ptr<float>(y);
      for (int x = 0; x < isz.width; ++x) {
        const double d = std::min({x + 0.5, y + 0.5, isz.width - x - 0.5, isz.height - y - 0.5});
        const float keep = static_cast<float>(1 - smoothstep(d / band - 1));
        row[x] = std::max(row[x], keep);
      }
    }
  }
  const double sigma = std::max(1.0, kFillBlur * std::max(isz.width, isz.height));
  cv::Mat num, den;
  cv::Mat w3;
  cv::merge(std::vector<cv::Mat>{w, w, w}, w3);
  cv::GaussianBlur(img.mul(w3), num, cv::Size(0, 0), sigma, sigma, cv::BORDER_REFLECT_101);
  cv::GaussianBlur(w, den, cv::Size(0, 0), sigma, sigma, cv::BORDER_REFLECT_101);
  const double total = cv::sum(w)[0];
  const cv::Scalar fallback = total > 0 ? cv::sum(img.mul(w3)) / total : cv::mean(img);
  cv::Mat plate(isz, CV_32FC3);
  for (int y = 0; y < isz.height; ++y) {
    const auto* n = num.ptr<cv::Vec3f>(y);
    const auto* d = den.ptr<float>(y);
    const auto* o = img.ptr<cv::Vec3f>(y);
    const auto* b = w.ptr<float>(y);
    auto* p = plate.ptr<cv::Vec3f>(y);
    for (int x = 0; x < isz.width; ++x) {
      // Background pixels stay; the person's are the blurred background around them.
      cv::Vec3f fill = d[x] > 1e-3f ? n[x] / d[x]
                                    : cv::Vec3f(static_cast<float>(fallback[0]),
                                                static_cast<float>(fallback[1]),
                                                static_cast<float>(fallback[2]));
      if (d[x] > 1e-3f && d[x] < 0.05f) {  // far from any background: towards the mean
        const float t = d[x] / 0.05f;
        for (int c = 0; c < 3; ++c) fill[c] = t * fill[c] + (1 - t) * static_cast<float>(fallback[c]);
      }
      p[x] = b[x] * o[x] + (1 - b[x]) * fill;
    }
  }
  // From the shrunk image's pixels to the backdrop's, then mirrored past the edges.
  cv::Matx23d mi = scaled(m, q, 0);
  const double sx = static_cast<double>(image.cols) / isz.width;
  const double sy = static_cast<double>(image.rows) / isz.height;
  cv::Matx23d mk;
  mk(0, 0) = mi(0, 0) * sx, mk(0, 1) = mi(0, 1) * sy;
  mk(1, 0) = mi(1, 0) * sx, mk(1, 1) = mi(1, 1) * sy;
  mk(0, 2) = mi(0, 0) * (0.5 * sx - 0.5) + mi(0, 1) * (0.5 * sy - 0.5) + mi(0, 2);
  mk(1, 2) = mi(1, 0) * (0.5 * sx - 0.5) + mi(1, 1) * (0.5 * sy - 0.5) + mi(1, 2);
  cv::Mat small_out;
  cv::warpAffine(plate, small_out, mk, small, cv::INTER_LINEAR, cv::BORDER_REFLECT_101);
  const double blur = std::max(1.0, kBackdropBlur * std::max(output.width, output.height) / q);
  cv::GaussianBlur(small_out, small_out, cv::Size(0, 0), blur, blur, cv::BORDER_REFLECT_101);
  // Dimmed: lower in contrast and darker, so the person stands out.
  const cv::Scalar mean = cv::mean(small_out);
  small_out.convertTo(small_out, CV_32FC3, kBackdropContrast * kBackdropLevel);
  small_out += mean * ((1 - kBackdropContrast) * kBackdropLevel);
  const cv::Rect2d pr = photo_rect(image.size(), scaled(m, q, 0));
  const double reach = kVignetteReach * std::min(output.width, output.height) / q;
  for (int y = 0; y < small.height; ++y) {
    auto* row = small_out.ptr<cv::Vec3f>(y);
    const double dy = std::max({pr.y - y, 0.0, y - (pr.y + pr.height)});
    for (int x = 0; x < small.width; ++x) {
      const double dx = std::max({pr.x - x, 0.0, x - (pr.x + pr.width)});
      row[x] *= static_cast<float>(1 - kVignette * (1 - std::exp(-std::hypot(dx, dy) / reach)));
    }
  }
  cv::Mat out;
  cv::resize(small_out, out, output, 0, 0, cv::INTER_LINEAR);
  out.convertTo(out, CV_8UC3);
  return out;
}

// OpenCV's bicubic kernel (a = -0.75) at offset t in [0, 1): the weights of the pixels at
// -1, 0, 1 and 2.
void cubic_weights(float t, float w[4]) {
  constexpr float a = -0.75f;
  w[0] = ((a * (t + 1) - 5 * a) * (t + 1) + 8 * a) * (t + 1) - 4 * a;
  w[1] = ((a + 2) * t - (a + 3)) * t * t + 1;
  w[2] = ((a + 2) * (1 - t) - (a + 3)) * (1 - t) * (1 - t) + 1;
  w[3] = 1.f - w[0] - w[1] - w[2];
}

// One axis of warp_cubic_scale(): for each of \p n output positions, its four source
// indices (clamped to 0..\p len - 1: the edge replicated) and weights. \p inv_k and
// \p inv_t map an output position to the source (the inverse transform's entries); the
// position is rounded to 1/1024 and then to 1/32 pixel in the fixed point of OpenCV's
// warpAffine, so the taps and weights are the ones it takes: across a row (\p across) it
// adds the rounded offset and the rounded step, down a column it rounds the sum.
void cubic_taps(int n, double inv_k, double inv_t, int len, bool across, std::vector<int>& idx,
                std::vector<float>& w) {
  constexpr int kAbScale = 1 << 10, kTab = 32;
  idx.resize(4 * static_cast<std::size_t>(n));
  w.resize(4 * static_cast<std::size_t>(n));
  const int half = kAbScale / kTab / 2;
  for (int i = 0; i < n; ++i) {
    const int at = across ? cvRound(inv_t * kAbScale) + cvRound(inv_k * i * kAbScale)
                          : cvRound((inv_k * i + inv_t) * kAbScale);
    const int fixed = (at + half) >> 5;  // 1/32 pixel
    const int whole = fixed >> 5;
    cubic_weights(static_cast<float>(fixed & (kTab - 1)) / kTab, &w[4 * static_cast<std::size_t>(i)]);
    for (int j = 0; j < 4; ++j) {
      idx[4 * static_cast<std::size_t>(i) + j] = std::clamp(whole - 1 + j, 0, len - 1);
    }
  }
}
}  // namespace

Result<Background> parse_background(std::string_view spec) {
  Background b;
  b.spec = std::string(spec);
  if (spec == "auto") return b;
  b.from_avatar = false;
  if (spec == "keep") return b;
  if (spec == "blur") {
    b.mode = avatar::BackgroundMode::kBlur;
    return b;
  }
  if (!spec.empty() && spec[0] == '#') {
    if (!parse_hex_colour(spec, b.colour)) {
      return make_error(Errc::kInvalidArgument,
                        fmt::format("background '{}' is not a colour: write six hex digits after "
                                    "'#', e.g. #00b140",
                                    spec));
    }
    b.mode = avatar::BackgroundMode::kColour;
    return b;
  }
  if (spec.empty()) {
    return make_error(Errc::kInvalidArgument,
                      "background is empty: use auto, keep, blur, a colour like #00b140 or an "
                      "image path");
  }
  const std::filesystem::path path{std::string(spec)};
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (!std::filesystem::exists(status)) {
    return make_error(Errc::kNotFound,
                      fmt::format("background image {} not found: give the path of a PNG or JPEG "
                                  "image, a colour like #00b140, auto, keep or blur",
                                  path.string()));
  }
  if (!std::filesystem::is_regular_file(status)) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("background image {} is not a regular file: give the path of a "
                                  "PNG or JPEG image",
                                  path.string()));
  }
  cv::Mat img = cv::imread(path.string(), cv::IMREAD_COLOR);
  if (img.empty()) {
    return make_error(Errc::kCorrupt,
                      fmt::format("background image {} cannot be decoded: use a PNG or JPEG file",
                                  path.string()));
  }
  b.mode = avatar::BackgroundMode::kImage;
  b.image = std::move(img);
  return b;
}

Background avatar_background(const avatar::Avatar& a) {
  Background b;
  b.from_avatar = false;
  b.mode = a.background;
  b.colour = a.background_colour;
  b.image = a.background_image;
  switch (a.background) {
    case avatar::BackgroundMode::kKeep: b.spec = "keep"; break;
    case avatar::BackgroundMode::kBlur: b.spec = "blur"; break;
    case avatar::BackgroundMode::kColour: b.spec = "colour"; break;
    case avatar::BackgroundMode::kImage: b.spec = "image"; break;
  }
  if (b.mode == avatar::BackgroundMode::kImage && b.image.empty()) b.mode = avatar::BackgroundMode::kKeep;
  return b;
}

bool is_drawing(const cv::Mat& image) { return flat_ground(image); }

bool covers_output(cv::Size image_size, const cv::Mat& to_output, cv::Size output) {
  cv::Matx23d inv;
  cv::invertAffineTransform(cv::Matx23d(to_output.ptr<double>()), inv);
  // The output's corner pixel centres must map into the image's pixel centres: there a
  // bilinear sample reads only real pixels.
  for (const cv::Point2d c : {cv::Point2d(0, 0), cv::Point2d(output.width - 1, 0),
                              cv::Point2d(0, output.height - 1),
                              cv::Point2d(output.width - 1, output.height - 1)}) {
    const double x = inv(0, 0) * c.x + inv(0, 1) * c.y + inv(0, 2);
    const double y = inv(1, 0) * c.x + inv(1, 1) * c.y + inv(1, 2);
    if (x < -kCoverSlack || y < -kCoverSlack || x > image_size.width - 1 + kCoverSlack ||
        y > image_size.height - 1 + kCoverSlack) {
      return false;
    }
  }
  return true;
}

void warp_cubic_scale(const cv::Mat& image, const cv::Matx23d& m, cv::Size size, cv::Mat& out) {
  CV_Assert(image.type() == CV_8UC3 && m(0, 1) == 0 && m(1, 0) == 0 && m(0, 0) != 0 && m(1, 1) != 0);
  std::vector<int> xi, yi;
  std::vector<float> xw, yw;
  cv::Matx23d inv;
  cv::invertAffineTransform(m, inv);
  cubic_taps(size.width, inv(0, 0), inv(0, 2), image.cols, true, xi, xw);
  cubic_taps(size.height, inv(1, 1), inv(1, 2), image.rows, false, yi, yw);
  // The source rows the output reads, interpolated across first (float, 3 channels).
  const auto [lo, hi] = std::minmax_element(yi.begin(), yi.end());
  const int r0 = *lo, rows = *hi - *lo + 1;
  cv::Mat across(rows, size.width, CV_32FC3);
  for (int r = 0; r < rows; ++r) {
    const auto* s = image.ptr<cv::Vec3b>(r0 + r);
    auto* d = across.ptr<cv::Vec3f>(r);
    for (int x = 0; x < size.width; ++x) {
      const int* i = &xi[4 * static_cast<std::size_t>(x)];
      const float* w = &xw[4 * static_cast<std::size_t>(x)];
      for (int ch = 0; ch < 3; ++ch) {
        d[x][ch] = w[0] * s[i[0]][ch] + w[1] * s[i[1]][ch] + w[2] * s[i[2]][ch] + w[3] * s[i[3]][ch];
      }
    }
  }
  out.create(size, CV_8UC3);
  const int n = 3 * size.width;
  for (int y = 0; y < size.height; ++y) {
    const int* i = &yi[4 * static_cast<std::size_t>(y)];
    const float* w = &yw[4 * static_cast<std::size_t>(y)];
    const float* a = across.ptr<float>(i[0] - r0);
    const float* b = across.ptr<float>(i[1] - r0);
    const float* c = across.ptr<float>(i[2] - r0);
    const float* e = across.ptr<float>(i[3] - r0);
    auto* d = out.ptr<std::uint8_t>(y);
    for (int k = 0; k < n; ++k) {
      const float v = w[0] * a[k] + w[1] * b[k] + w[2] * c[k] + w[3] * e[k];
      d[k] = static_cast<std::uint8_t>(std::clamp(v + 0.5f, 0.f, 255.f));
    }
  }
}

cv::Mat compose_framed(const cv::Mat& image, const cv::Mat& matte, const cv::Mat& to_output,
                       cv::Size output, const Mesh& mesh, const Background& background) {
  const cv::Matx23d m(to_output.ptr<double>());
  const bool covered = covers_output(image.size(), to_output, output);
  // An enlarged photo is interpolated bicubically: bilinear ramps between its pixels read
  // as smeared, a small photo shown large looks sharper this way. (Drawings on a flat
  // ground keep the bilinear warp they were tuned with.)
  const bool drawing = flat_ground(image);
  const bool enlarged = (std::abs(m(0, 0)) > 1 || std::abs(m(1, 1)) > 1) && !drawing;
  const int interpolation = enlarged ? cv::INTER_CUBIC : cv::INTER_LINEAR;
  using avatar::BackgroundMode;
  const bool separable = interpolation == cv::INTER_CUBIC && image.type() == CV_8UC3 &&
                         m(0, 1) == 0 && m(1, 0) == 0;
  auto warp = [&](const cv::Mat& src, const cv::Matx23d& to, cv::Size size, cv::Mat& out) {
    if (separable) {
      warp_cubic_scale(src, to, size, out);
    } else {
      cv::warpAffine(src, out, to, size, interpolation, cv::BORDER_REPLICATE);
    }
  };
  if (background.mode == BackgroundMode::kKeep && (covered || drawing)) {
    cv::Mat framed;
    warp(image, m, output, framed);
    return framed;
  }

  // How much of the avatar shows: the photo (its edges feathered) and, unless kept, only
  // its person. Where the photo's coverage is 0 the frame is what lies behind, so the
  // photo and its matte are warped, and blended, in the coverage's bounding box only
  // (28 % of a 1280x720 frame for takeo's 2:3 portrait).
  const cv::Mat photo = covered ? cv::Mat() : feathered_coverage(image.size(), m, output);
  const cv::Rect roi = photo.empty() ? cv::Rect(cv::Point(0, 0), output) : cv::boundingRect(photo);
  // What shows behind: the backdrop, a colour or an image, whole-frame (its own copy: the
  // photo is blended into it).
  cv::Mat framed;
  if (background.mode == BackgroundMode::kColour) {
    framed = cv::Mat(output, CV_8UC3, background.colour);
  } else if (background.mode == BackgroundMode::kImage && !background.image.empty()) {
    framed = cover(background.image, output);
  } else {
    framed = backdrop(image, matte, m, output);
  }
  if (roi.empty()) return framed;
  // The photo's transform into the box.
  cv::Matx23d in_roi = m;
  in_roi(0, 2) -= roi.x;
  in_roi(1, 2) -= roi.y;
  cv::Mat front;
  warp(image, in_roi, roi.size(), front);
  cv::Mat person;
  if (background.mode != BackgroundMode::kKeep) {
    if (!matte.empty()) {
      cv::warpAffine(matte, person, in_roi, roi.size(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    } else {
      person = head_mask(mesh, output)(roi);
    }
  }
  for (int y = 0; y < roi.height; ++y) {
    const auto* f = front.ptr<cv::Vec3b>(y);
    auto* g = framed.ptr<cv::Vec3b>(roi.y + y) + roi.x;
    const auto* c = photo.empty() ? nullptr : photo.ptr<std::uint8_t>(roi.y + y) + roi.x;
    const auto* a = person.empty() ? nullptr : person.ptr<std::uint8_t>(y);
    for (int x = 0; x < roi.width; ++x) {
      const int w = (c ? c[x] : 255) * (a ? a[x] : 255);
      for (int ch = 0; ch < 3; ++ch) {
        g[x][ch] = static_cast<std::uint8_t>((f[x][ch] * w + g[x][ch] * (255 * 255 - w) +
                                              255 * 255 / 2) / (255 * 255));
      }
    }
  }
  return framed;
}

}  // namespace guise::render
