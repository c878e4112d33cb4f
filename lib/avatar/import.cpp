#include "avatar/import.hpp"

#include "avatar/image_file.hpp"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "avatar/annotation.hpp"
#include "avatar/package.hpp"
#include "core/option_check.hpp"
#include "track/detector.hpp"

namespace guise::avatar {
namespace {

struct Canvas {
  cv::Mat gray;
  double scale = 1;  // canvas pixels per image pixel
  int pad = 0;       // image pixels added on each side before scaling
};

Canvas make_canvas(const cv::Mat& bgr, const ImportOptions& o) {
  Canvas c;
  cv::Mat gray;
  cv::cvtColor(bgr, gray, cv::COLOR_BGR2GRAY);
  const int longer = std::max(bgr.cols, bgr.rows);
  c.pad = static_cast<int>(std::lround(o.pad_fraction * longer));
  cv::Mat padded;
  // A flat border of the image's mean: a replicated border grows streaks in which the
  // HOG detector finds false faces larger than the real one.
  cv::copyMakeBorder(gray, padded, c.pad, c.pad, c.pad, c.pad, cv::BORDER_CONSTANT,
                     cv::mean(gray));
  const int side = std::max(padded.cols, padded.rows);
  double k = 1.0;
  if (side < o.min_canvas_px) k = static_cast<double>(o.min_canvas_px) / side;
  if (side > o.max_canvas_px) k = static_cast<double>(o.max_canvas_px) / side;
  // Faces of min_face_px must reach the HOG window in the detector's copy.
  c.scale = k;
  if (k != 1.0) {
    cv::resize(padded, c.gray, cv::Size(), k, k, k < 1 ? cv::INTER_AREA : cv::INTER_CUBIC);
  } else {
    c.gray = padded;
  }
  return c;
}

double overlap(const cv::Rect& a, const cv::Rect& b) {
  const double i = (a & b).area();
  return i / std::max(1.0, static_cast<double>(std::min(a.area(), b.area())));
}

std::vector<cv::Rect> detect(const Canvas& c, const ImportOptions& o) {
  // HOG is brittle near its window size: a face of about 90 px is found at one scale and
  // missed at a slightly different one. Search at two scales (faces down to min_face_px
  // and down to 2/3 of it) and merge, capping the searched image size for time.
  std::vector<cv::Rect> boxes;
  const int side = std::max(c.gray.cols, c.gray.rows);
  for (double f : {1.0, 2.0 / 3.0}) {
    track::DetectorOptions d;
    double min_face_canvas = std::max(1.0, o.min_face_px * f * c.scale);
    min_face_canvas = std::max(min_face_canvas, d.hog_window_px * side / static_cast<double>(o.max_search_px));
    d.min_face_fraction = static_cast<float>(min_face_canvas / c.gray.rows);
    d.fallback_full_resolution = false;
    track::Detector det(d);
    for (const cv::Rect& b : det.detect(c.gray)) {
      bool dup = false;
      for (const cv::Rect& k : boxes) dup = dup || overlap(b, k) > 0.5;
      if (!dup) boxes.push_back(b);
    }
  }
  std::stable_sort(boxes.begin(), boxes.end(),
                   [](const cv::Rect& a, const cv::Rect& b) { return a.area() > b.area(); });
  return boxes;
}

}  // namespace

int count_faces(const cv::Mat& bgr, const ImportOptions& options) {
  if (bgr.empty()) return 0;
  return static_cast<int>(detect(make_canvas(bgr, options), options).size());
}

Result<Avatar> annotate_image(const cv::Mat& bgr, const ImportOptions& o,
                              const track::Aligner& aligner, const std::string& origin) {
  if (auto ok = o.validate(); !ok) return ok.error();
  if (bgr.empty() || bgr.type() != CV_8UC3) {
    return make_error(Errc::kInvalidArgument, fmt::format("{}: not an 8-bit colour image", origin));
  }
  const Canvas c = make_canvas(bgr, o);
  const std::vector<cv::Rect> boxes = detect(c, o);
  if (boxes.empty()) {
    // `guisectl annotate` saves into the same avatar folder as the import, under the image's
    // stem unless told otherwise.
    const std::string use =
        o.name.empty() ? std::string()
                       : fmt::format(" --name {}`, then `guisectl avatar use {}", o.name, o.name);
    return make_error(Errc::kNotFound,
                      fmt::format("{}: no face found; for a drawing, a mask or a face the detector "
                                  "misses, place the 68 points by hand with `guisectl annotate {}{}`",
                                  origin, origin, use));
  }
  const int k = o.face_index < 0 ? 0 : o.face_index;
  if (k >= static_cast<int>(boxes.size())) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("{}: --face {} asked for, but {} face{} found (numbered from 0, "
                                  "largest first)", origin, o.face_index, boxes.size(),
                                  boxes.size() == 1 ? "" : "s"));
  }
  // Two passes as the tracker acquires a face: the detector box, then the box of the
  // predictor's training convention refined from that first shape.
  const track::Shape2D first = aligner.fit(c.gray, cv::Rect2f(boxes[k]), true);
  const track::Shape2D fitted = aligner.fit(c.gray, track::box_from_shape(first), true);
  Avatar a;
  a.name = o.name;
  a.image = bgr.clone();
  const float inv = static_cast<float>(1.0 / c.scale);
  const float maxx = static_cast<float>(bgr.cols - 1), maxy = static_cast<float>(bgr.rows - 1);
  for (int i = 0; i < kNumPoints; ++i) {
    // A tight crop may cut the jaw: points past the border are moved onto it.
    a.landmarks(i, 0) = std::clamp(fitted(i, 0) * inv - static_cast<float>(c.pad), 0.f, maxx);
    a.landmarks(i, 1) = std::clamp(fitted(i, 1) * inv - static_cast<float>(c.pad), 0.f, maxy);
  }
  if (auto ok = validate_landmarks(a.landmarks, bgr.size(), "/landmarks"); !ok) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("{}: the face found gives an unusable annotation ({}); annotate "
                                  "it with `guisectl annotate {}`", origin, ok.error().message, origin));
  }
  a.pupils = pupils_from_eyes(a.landmarks);
  a.has_pupils = true;
  // A photo's own background, blurred behind the person, is what a caller expects to see.
  a.background = BackgroundMode::kBlur;
  return a;
}

Result<cv::Mat> read_photo(const std::filesystem::path& image_path) {
  // A regular file: empty, not an image, or huge (refused from its header, before decoding
  // takes gigabytes), each with its own message. A folder is refused; anything else (a
  // fifo: the import waits, off the control thread, for what is written into it) is
  // decoded as it comes.
  std::error_code ec;
  cv::Mat bgr;
  if (std::filesystem::is_directory(image_path, ec)) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("{} is a folder, not an image: give the path of a PNG or JPEG "
                                  "photo", image_path.string()));
  }
  if (std::filesystem::is_regular_file(image_path, ec)) {
    auto read = read_image_file(image_path, cv::IMREAD_COLOR, "image");
    if (!read) return read.error();
    bgr = std::move(*read);
  } else {
    bgr = cv::imread(image_path.string(), cv::IMREAD_COLOR);
  }
  if (bgr.empty()) {
    return make_error(Errc::kCorrupt,
                      fmt::format("{}: cannot read the image (missing, or not PNG/JPEG/PPM)",
                                  image_path.string()));
  }
  return bgr;
}

Result<Avatar> import_photo(const cv::Mat& bgr, const std::filesystem::path& image_path,
                            const ImportOptions& options, const track::Aligner& aligner) {
  ImportOptions o = options;
  if (o.name.empty()) o.name = image_path.stem().string();
  auto a = annotate_image(bgr, o, aligner, image_path.string());
  if (!a) return a;
  auto matte = compute_matte(a->image, a->landmarks, o.matte);
  if (!matte) {
    return make_error(matte.error().code, fmt::format("{}: {}", image_path.string(), matte.error().message));
  }
  a->matte = std::move(*matte);
  return a;
}

Result<Avatar> import_avatar(const std::filesystem::path& image_path, const ImportOptions& options,
                             const track::Aligner& aligner) {
  auto bgr = read_photo(image_path);
  if (!bgr) return bgr.error();
  return import_photo(*bgr, image_path, options, aligner);
}

Result<void> ImportOptions::validate() const {
  return OptionCheck("import options")
      .at_least("face_index", face_index, -1)
      .in_range("pad_fraction", pad_fraction, 0, 2)
      .in_range("min_face_px", min_face_px, 16, 4096)
      .in_range("min_canvas_px", min_canvas_px, 64, 16384)
      .in_range("max_canvas_px", max_canvas_px, min_canvas_px, 16384)
      .in_range("max_search_px", max_search_px, 64, 16384)
      .nested(matte.validate())
      .result();
}

}  // namespace guise::avatar
