#include "avatar/annotation.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "avatar/import.hpp"
#include "avatar/matte.hpp"
#include "avatar/package.hpp"
#include "core/expressions.hpp"
#include "track/shape_model.hpp"
#include "track/tracker.hpp"

namespace guise::avatar {
namespace {

namespace fs = std::filesystem;

// Undo history kept; a state is 68 points and two pupils (under 1 KiB).
constexpr size_t kMaxUndo = 1000;
// Pupil radius as a fraction of the eye's corner distance (import_avatar's choice).
constexpr float kPupilEyeFraction = 0.2f;

cv::Point2f clamp_into(cv::Point2f p, cv::Size s) {
  return {std::clamp(p.x, 0.f, static_cast<float>(s.width - 1)),
          std::clamp(p.y, 0.f, static_cast<float>(s.height - 1))};
}

bool inside(cv::Point2f p, cv::Size s) {
  return p.x >= 0.f && p.y >= 0.f && p.x <= s.width - 1.f && p.y <= s.height - 1.f;
}

cv::Point2f eye_centre(const Landmarks& l, int eye) {
  cv::Point2f c(0, 0);
  const PointRange r = landmark::eye(eye);
  for (int i = r.first; i < r.end(); ++i) c += cv::Point2f(l(i, 0), l(i, 1));
  return c * (1.f / 6.f);
}

bool same_path(const fs::path& a, const fs::path& b) {
  if (a.empty() || b.empty()) return false;
  std::error_code ec1, ec2;
  const fs::path ca = fs::weakly_canonical(fs::absolute(a), ec1);
  const fs::path cb = fs::weakly_canonical(fs::absolute(b), ec2);
  return !ec1 && !ec2 && ca == cb;
}

}  // namespace

PointGroup group_of(int i) {
  for (int g = 0; g + 1 < kNumPointGroups; ++g) {
    if (group_range(static_cast<PointGroup>(g)).contains(i)) return static_cast<PointGroup>(g);
  }
  return PointGroup::kMouth;
}

PointRange group_range(PointGroup g) {
  switch (g) {
    case PointGroup::kJaw: return landmark::kJaw;
    case PointGroup::kRightBrow: return landmark::kRightBrow;
    case PointGroup::kLeftBrow: return landmark::kLeftBrow;
    case PointGroup::kNose: return landmark::kNose;
    case PointGroup::kRightEye: return landmark::kRightEye;
    case PointGroup::kLeftEye: return landmark::kLeftEye;
    case PointGroup::kMouth: return landmark::kMouth;
  }
  return {0, 0};
}

const char* group_name(PointGroup g) {
  switch (g) {
    case PointGroup::kJaw: return "jaw";
    case PointGroup::kRightBrow: return "right brow";
    case PointGroup::kLeftBrow: return "left brow";
    case PointGroup::kNose: return "nose";
    case PointGroup::kRightEye: return "right eye";
    case PointGroup::kLeftEye: return "left eye";
    case PointGroup::kMouth: return "mouth";
  }
  return "?";
}

std::array<Pupil, 2> pupils_from_eyes(const Landmarks& l) {
  std::array<Pupil, 2> p;
  for (int e = 0; e < 2; ++e) {
    const int b = landmark::eye(e).first;
    const float width = (l.row(b + 3) - l.row(b)).norm();
    p[e] = {eye_centre(l, e), std::max(1.f, kPupilEyeFraction * width)};
  }
  return p;
}

Result<Landmarks> frontal_template(const fs::path& model_dir) {
  const fs::path dir = model_dir.empty() ? track::default_model_dir() : model_dir;
  auto model = track::load_shape_model(dir / "shape_model.txt");
  if (!model) return model.error();
  // Weak perspective, frontal pose: the projection is the mean's x and y.
  return Landmarks(model->mean.leftCols<2>());
}

Landmarks place_template(const Landmarks& tmpl, cv::Size size, const std::optional<cv::Rect2f>& box,
                         float face_fraction) {
  const Eigen::RowVector2f lo = tmpl.colwise().minCoeff(), hi = tmpl.colwise().maxCoeff();
  const Eigen::RowVector2f extent = (hi - lo).cwiseMax(1e-6f);
  const Eigen::RowVector2f centre = 0.5f * (lo + hi);
  float scale;
  Eigen::RowVector2f target;
  if (box) {
    scale = std::min(box->width / extent.x(), box->height / extent.y());
    target = {box->x + 0.5f * box->width, box->y + 0.5f * box->height};
  } else {
    const float side = face_fraction * static_cast<float>(std::min(size.width, size.height));
    scale = side / extent.maxCoeff();
    target = {0.5f * (size.width - 1), 0.5f * (size.height - 1)};
  }
  Landmarks out;
  for (int i = 0; i < kNumPoints; ++i) {
    const Eigen::RowVector2f p = (tmpl.row(i) - centre) * scale + target;
    const cv::Point2f c = clamp_into({p.x(), p.y()}, size);
    out(i, 0) = c.x;
    out(i, 1) = c.y;
  }
  return out;
}

Result<Placement> initial_placement(const cv::Mat& bgr, const Landmarks& tmpl,
                                    const track::Aligner* aligner,
                                    const std::optional<cv::Rect2f>& box) {
  if (bgr.empty() || bgr.type() != CV_8UC3) {
    return make_error(Errc::kInvalidArgument, "annotate: not an 8-bit colour image");
  }
  Placement p;
  if (box) {
    const cv::Rect2f whole(0, 0, static_cast<float>(bgr.cols), static_cast<float>(bgr.rows));
    if (box->width < 2 || box->height < 2 || (*box & whole).area() < 0.99f * box->area()) {
      return make_error(Errc::kInvalidArgument,
                        fmt::format("--box {},{},{},{}: must lie inside the {}x{} image and be at "
                                    "least 2x2 pixels", box->x, box->y, box->width, box->height,
                                    bgr.cols, bgr.rows));
    }
    p.landmarks = place_template(tmpl, bgr.size(), box);
    p.source = PlacementSource::kBox;
    p.note = "template fitted to the given box";
  } else {
    std::string why = "face detection not used";
    if (aligner) {
      auto a = annotate_image(bgr, {}, *aligner, "image");
      if (a) {
        p.landmarks = a->landmarks;
        p.pupils = a->pupils;
        p.source = PlacementSource::kFace;
        p.note = "68 points from the face tracker";
        return p;
      }
      why = a.error().code == Errc::kNotFound ? "no face found" : a.error().message;
    }
    p.landmarks = place_template(tmpl, bgr.size());
    p.source = PlacementSource::kTemplate;
    p.note = fmt::format("{}: mean face template centred, drag the points onto the face", why);
  }
  p.pupils = pupils_from_eyes(p.landmarks);
  return p;
}

cv::Point2f View::to_screen(cv::Point2f image) const {
  return (image + cv::Point2f(0.5f, 0.5f)) * zoom + offset;
}

cv::Point2f View::to_image(cv::Point2f screen) const {
  return (screen - offset) * (1.f / zoom) - cv::Point2f(0.5f, 0.5f);
}

View View::fit(cv::Size image, cv::Size window, float max_zoom) {
  View v;
  if (image.width <= 0 || image.height <= 0 || window.width <= 0 || window.height <= 0) return v;
  v.zoom = std::min({max_zoom, static_cast<float>(window.width) / image.width,
                     static_cast<float>(window.height) / image.height});
  v.zoom = std::clamp(v.zoom, kMinZoom, kMaxZoom);
  v.offset = {0.5f * (window.width - v.zoom * image.width),
              0.5f * (window.height - v.zoom * image.height)};
  return v;
}

void View::zoom_about(cv::Point2f screen, float factor) {
  const cv::Point2f anchor = to_image(screen);
  zoom = std::clamp(zoom * factor, kMinZoom, kMaxZoom);
  offset += screen - to_screen(anchor);
}

const std::vector<std::string>& basic_expressions() {
  static const std::vector<std::string> names(kBasicExpressions.begin(), kBasicExpressions.end());
  return names;
}

bool Annotation::State::operator==(const State& o) const {
  if (landmarks != o.landmarks) return false;
  if (keyframes.size() != o.keyframes.size()) return false;
  for (std::size_t k = 0; k < keyframes.size(); ++k) {
    if (keyframes[k].name != o.keyframes[k].name || keyframes[k].landmarks != o.keyframes[k].landmarks) {
      return false;
    }
  }
  for (int e = 0; e < 2; ++e) {
    if (pupils[e].centre != o.pupils[e].centre || pupils[e].radius != o.pupils[e].radius) return false;
  }
  if (matte.data == o.matte.data) return true;
  return matte.size() == o.matte.size() && !matte.empty() && cv::norm(matte, o.matte, cv::NORM_INF) == 0;
}

Annotation::Annotation(Avatar a, fs::path source) : avatar_(std::move(a)), own_package_(std::move(source)) {
  if (!avatar_.has_pupils) {
    avatar_.pupils = pupils_from_eyes(avatar_.landmarks);
    avatar_.has_pupils = true;
  }
  // Unsaved changes are the user's edits: the starting placement is not one.
  saved_ = state();
}

Result<Annotation> Annotation::create(Avatar avatar, fs::path source_package) {
  if (avatar.image.empty() || avatar.image.type() != CV_8UC3) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("avatar '{}': no 8-bit colour image to annotate", avatar.name));
  }
  return Annotation(std::move(avatar), std::move(source_package));
}

cv::Point2f Annotation::point(int i) const {
  const Landmarks& l = points();
  return {l(i, 0), l(i, 1)};
}

cv::Point2f Annotation::neutral_point(int i) const {
  return {avatar_.landmarks(i, 0), avatar_.landmarks(i, 1)};
}

const Landmarks& Annotation::points() const {
  if (!layer_.empty()) {
    for (const Keyframe& k : avatar_.keyframes) {
      if (k.name == layer_) return k.landmarks;
    }
  }
  return avatar_.landmarks;
}

Landmarks& Annotation::edit_points() {
  if (layer_.empty()) return avatar_.landmarks;
  for (Keyframe& k : avatar_.keyframes) {
    if (k.name == layer_) return k.landmarks;
  }
  avatar_.keyframes.push_back({layer_, avatar_.landmarks});
  return avatar_.keyframes.back().landmarks;
}

Result<void> Annotation::select_layer(const std::string& name) {
  const bool neutral = name.empty() || name == "neutral";
  if (!neutral && !valid_keyframe_name(name)) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("'{}' is not a keyframe name: use {}", name, kKeyframeNameRule));
  }
  if (drag_) end_drag();
  if (stroke_) end_matte_stroke();
  layer_ = neutral ? std::string() : name;
  last_tag_.clear();
  return {};
}

bool Annotation::layer_exists() const { return layer_.empty() || &points() != &avatar_.landmarks; }

bool Annotation::remove_keyframe() {
  if (!layer_exists() || layer_.empty()) return false;
  record("");
  std::erase_if(avatar_.keyframes, [&](const Keyframe& k) { return k.name == layer_; });
  return true;
}

std::vector<std::string> Annotation::layers() const {
  std::vector<std::string> out{""};
  for (const Keyframe& k : avatar_.keyframes) out.push_back(k.name);
  for (const std::string& e : basic_expressions()) {
    if (std::find(out.begin(), out.end(), e) == out.end()) out.push_back(e);
  }
  return out;
}

int Annotation::hit_test(cv::Point2f screen, const View& view, float radius_px) const {
  int best = -1;
  float best_d2 = radius_px * radius_px;
  for (int i = 0; i < kNumPoints; ++i) {
    const cv::Point2f d = view.to_screen(point(i)) - screen;
    const float d2 = d.dot(d);
    if (d2 <= best_d2 && (best < 0 || d2 < best_d2)) {
      best = i;
      best_d2 = d2;
    }
  }
  return best;
}

int Annotation::pupil_hit_test(cv::Point2f screen, const View& view, float radius_px) const {
  if (!layer_.empty()) return -1;  // pupils belong to the neutral face
  int best = -1;
  float best_d = std::numeric_limits<float>::max();
  for (int e = 0; e < 2; ++e) {
    const cv::Point2f d = view.to_screen(avatar_.pupils[e].centre) - screen;
    const float dist = std::sqrt(d.dot(d));
    if (dist <= std::max(radius_px, avatar_.pupils[e].radius * view.zoom) && dist < best_d) {
      best = e;
      best_d = dist;
    }
  }
  return best;
}

int Annotation::nearest_eye(cv::Point2f image) const {
  const cv::Point2f d0 = eye_centre(points(), 0) - image;
  const cv::Point2f d1 = eye_centre(points(), 1) - image;
  return d1.dot(d1) < d0.dot(d0) ? 1 : 0;
}

Annotation::State Annotation::state() const {
  return {avatar_.landmarks, avatar_.pupils, avatar_.keyframes, avatar_.matte};
}

void Annotation::restore(const State& s) {
  avatar_.landmarks = s.landmarks;
  avatar_.pupils = s.pupils;
  avatar_.keyframes = s.keyframes;
  avatar_.matte = s.matte;
}

void Annotation::begin_matte_stroke(bool add) {
  if (stroke_) end_matte_stroke();
  stroke_ = Stroke{add, false, {}, state()};
  last_tag_.clear();
  if (avatar_.matte.empty()) {
    auto m = compute_matte(avatar_.image, avatar_.landmarks);
    avatar_.matte = m ? *m : cv::Mat(avatar_.image.size(), CV_8UC1, cv::Scalar(0));
  } else {
    avatar_.matte = avatar_.matte.clone();  // the recorded state keeps the old one
  }
}

void Annotation::paint_matte(cv::Point2f image, float radius) {
  if (!stroke_) return;
  constexpr int kBits = 4;
  constexpr float kOne = 1 << kBits;
  const cv::Scalar v(stroke_->add ? 255 : 0);
  const float r = std::max(0.5f, radius);
  const cv::Point c(cvRound(image.x * kOne), cvRound(image.y * kOne));
  cv::circle(avatar_.matte, c, cvRound(r * kOne), v, cv::FILLED, cv::LINE_AA, kBits);
  if (stroke_->has_last) {
    const cv::Point l(cvRound(stroke_->last.x * kOne), cvRound(stroke_->last.y * kOne));
    cv::line(avatar_.matte, l, c, v, std::max(1, cvRound(2 * r)), cv::LINE_AA, kBits);
  }
  stroke_->last = image;
  stroke_->has_last = true;
}

void Annotation::end_matte_stroke() {
  if (!stroke_) return;
  const State before = stroke_->before;
  stroke_.reset();
  if (state() == before) return;
  const State after = state();
  restore(before);
  record("");
  restore(after);
}

void Annotation::record(const std::string& tag) {
  if (!tag.empty() && tag == last_tag_ && !undo_.empty()) return;
  undo_.push_back(state());
  if (undo_.size() > kMaxUndo) undo_.erase(undo_.begin());
  redo_.clear();
  last_tag_ = tag;
}

void Annotation::move_target(int index, bool group, cv::Point2f delta) {
  const cv::Size size = image_size();
  const bool neutral = layer_.empty();
  Landmarks& l = edit_points();
  if (!group) {
    const cv::Point2f p = clamp_into(cv::Point2f(l(index, 0), l(index, 1)) + delta, size);
    l(index, 0) = p.x;
    l(index, 1) = p.y;
    return;
  }
  // The group moves rigidly, so the delta is limited to what keeps all of it inside.
  const PointRange moved = group_range(group_of(index));
  const int b = moved.first, e = moved.end();
  const Eigen::RowVector2f lo = l.middleRows(b, moved.count).colwise().minCoeff();
  const Eigen::RowVector2f hi = l.middleRows(b, moved.count).colwise().maxCoeff();
  const float dx = std::clamp(delta.x, -lo.x(), std::max(0.f, size.width - 1.f - hi.x()));
  const float dy = std::clamp(delta.y, -lo.y(), std::max(0.f, size.height - 1.f - hi.y()));
  for (int i = b; i < e; ++i) {
    l(i, 0) += dx;
    l(i, 1) += dy;
  }
  const PointGroup g = group_of(index);
  if (neutral && (g == PointGroup::kRightEye || g == PointGroup::kLeftEye)) {
    Pupil& p = avatar_.pupils[g == PointGroup::kRightEye ? 0 : 1];
    p.centre = clamp_into(p.centre + cv::Point2f(dx, dy), size);
  }
}

void Annotation::begin_drag(int index, cv::Point2f grab, bool group) {
  if (index < 0 || index >= kNumPoints) return;
  drag_ = Drag{index, group, point(index) - grab, state()};
  last_tag_.clear();
}

void Annotation::drag_to(cv::Point2f to) {
  if (!drag_) return;
  // From the state at the grab, so clamping at a border does not accumulate.
  restore(drag_->before);
  move_target(drag_->index, drag_->group, to + drag_->grab_offset - point(drag_->index));
}

void Annotation::end_drag() {
  if (!drag_) return;
  const State before = drag_->before;
  drag_.reset();
  if (state() == before) return;
  const State after = state();
  restore(before);
  record("");
  restore(after);
}

void Annotation::nudge(int index, cv::Point2f delta, bool group) {
  if (index < 0 || index >= kNumPoints) return;
  record(fmt::format("nudge {} {}", index, group));
  move_target(index, group, delta);
}

void Annotation::set_point(int index, cv::Point2f p) {
  if (index < 0 || index >= kNumPoints) return;
  record("");
  Landmarks& l = edit_points();
  l(index, 0) = p.x;
  l(index, 1) = p.y;
}

int Annotation::set_pupil(cv::Point2f image) {
  if (!layer_.empty()) return -1;
  const int eye = nearest_eye(image);
  record("");
  avatar_.pupils[eye].centre = clamp_into(image, image_size());
  return eye;
}

void Annotation::set_pupil_radius(int eye, float radius) {
  if (eye < 0 || eye > 1 || !layer_.empty()) return;
  const float max_r = static_cast<float>(std::max(image_size().width, image_size().height));
  const float r = std::clamp(radius, kMinPupilRadius, max_r);
  if (r == avatar_.pupils[eye].radius) return;
  record(fmt::format("radius {}", eye));
  avatar_.pupils[eye].radius = r;
}

bool Annotation::undo() {
  if (undo_.empty()) return false;
  redo_.push_back(state());
  restore(undo_.back());
  undo_.pop_back();
  last_tag_.clear();
  return true;
}

bool Annotation::redo() {
  if (redo_.empty()) return false;
  undo_.push_back(state());
  restore(redo_.back());
  redo_.pop_back();
  last_tag_.clear();
  return true;
}

bool Annotation::dirty() const { return !(state() == saved_); }

Result<void> Annotation::validate() const {
  constexpr const char* kWhat =
      "; move the points onto the face (every point inside the image) before saving";
  const cv::Size size = image_size();
  if (auto ok = validate_landmarks(avatar_.landmarks, size, "/landmarks"); !ok) {
    return make_error(Errc::kInvalidArgument, ok.error().message + kWhat);
  }
  for (const Keyframe& k : avatar_.keyframes) {
    if (auto ok = validate_landmarks(k.landmarks, size, "/keyframes/" + k.name); !ok) {
      return make_error(Errc::kInvalidArgument,
                        fmt::format("{}; press k to edit keyframe '{}' and move its points onto "
                                    "the face", ok.error().message, k.name));
    }
  }
  const char* eyes[2] = {"right", "left"};
  for (int e = 0; e < 2; ++e) {
    const Pupil& p = avatar_.pupils[e];
    if (!std::isfinite(p.centre.x) || !std::isfinite(p.centre.y) || !inside(p.centre, size)) {
      return make_error(Errc::kInvalidArgument,
                        fmt::format("/pupils/{}/centre: ({}, {}) is not inside the {}x{} image; "
                                    "right-click the pupil to place it", eyes[e], p.centre.x,
                                    p.centre.y, size.width, size.height));
    }
    if (!std::isfinite(p.radius) || p.radius <= 0 || p.radius > std::max(size.width, size.height)) {
      return make_error(Errc::kInvalidArgument,
                        fmt::format("/pupils/{}/radius: {} is not a positive size within the "
                                    "image; scroll over the pupil to size it", eyes[e], p.radius));
    }
  }
  return {};
}

Result<void> Annotation::check_target(const fs::path& package_dir, bool force) const {
  const fs::path dir = package_dir.has_filename() ? package_dir : package_dir.parent_path();
  const std::string folder = dir.filename().string();
  if (!valid_package_name(folder)) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("package folder '{}' ({}): use letters, digits, '.', '_' or "
                                  "'-' (at most 64, not starting with '.'); pass another --name "
                                  "or --out", folder, dir.string()));
  }
  std::error_code ec;
  if (fs::exists(dir, ec) && !force && !same_path(dir, own_package_)) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("{} already exists; pass --force to replace it, or choose "
                                  "another --name or --out", dir.string()));
  }
  return {};
}

Result<fs::path> Annotation::save(const fs::path& package_dir, bool force) {
  if (auto ok = validate(); !ok) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("not saved: {}", ok.error().message));
  }
  if (auto ok = check_target(package_dir, force); !ok) {
    return make_error(ok.error().code, "not saved: " + ok.error().message);
  }
  const fs::path dir = package_dir.has_filename() ? package_dir : package_dir.parent_path();
  const std::string folder = dir.filename().string();
  std::error_code ec;
  const bool exists = fs::exists(dir, ec);
  fs::path parent = dir.parent_path();
  if (parent.empty()) parent = ".";
  // A new annotation (a drawing, a photo the detector missed) has no matte yet: computed
  // from the points placed, so the package is saved with it.
  Avatar out = avatar_;
  if (out.matte.empty()) {
    if (auto m = compute_matte(out.image, out.landmarks); m) out.matte = std::move(*m);
  }
  auto saved = save_package(out, parent, folder, exists);
  if (!saved) return make_error(saved.error().code, "not saved: " + saved.error().message);
  avatar_.matte = out.matte;
  own_package_ = *saved;
  saved_ = state();
  return *saved;
}

}  // namespace guise::avatar
