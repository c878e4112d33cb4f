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
}  // namespace

Result<Background> parse_background(std::string_view spec) {
  Background b;
  b.spec = std::string(spec);
  if (spec == "keep") return b;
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
                      "background is empty: use keep, a colour like #00b140 or an image path");
  }
  const std::filesystem::path path{std::string(spec)};
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    return make_error(Errc::kNotFound,
                      fmt::format("background image {} not found: give the path of a PNG or JPEG "
                                  "image, a colour like #00b140, or keep",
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
  b.mode = a.background;
  b.colour = a.background_colour;
  b.image = a.background_image;
  b.spec = a.background == avatar::BackgroundMode::kKeep     ? "keep"
           : a.background == avatar::BackgroundMode::kColour ? "colour"
                                                              : "image";
  if (b.mode == avatar::BackgroundMode::kImage && b.image.empty()) b.mode = avatar::BackgroundMode::kKeep;
  return b;
}

void replace_background(cv::Mat& framed, const cv::Mat& alpha, const Mesh& mesh,
                        const Background& background) {
  if (background.mode == avatar::BackgroundMode::kKeep || framed.empty()) return;
  const cv::Size size = framed.size();
  cv::Mat bg;
  if (background.mode == avatar::BackgroundMode::kImage && !background.image.empty()) {
    bg = cover(background.image, size);
  } else {
    bg = cv::Mat(size, CV_8UC3, background.colour);
  }
  const cv::Mat mask = alpha.empty() ? head_mask(mesh, size) : alpha;
  for (int y = 0; y < size.height; ++y) {
    auto* f = framed.ptr<cv::Vec3b>(y);
    const auto* g = bg.ptr<cv::Vec3b>(y);
    const auto* a = mask.ptr<std::uint8_t>(y);
    for (int x = 0; x < size.width; ++x) {
      const int w = a[x];
      for (int c = 0; c < 3; ++c) {
        f[x][c] = static_cast<std::uint8_t>((f[x][c] * w + g[x][c] * (255 - w) + 127) / 255);
      }
    }
  }
}

}  // namespace guise::render
