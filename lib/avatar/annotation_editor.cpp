#include "avatar/annotation_editor.hpp"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "core/option_check.hpp"

namespace guise::avatar {
namespace {

constexpr int kPointRadiusPx = 3;
constexpr int kSelectedRadiusPx = 5;
constexpr double kFontScale = 0.4;
constexpr int kSubpixelBits = 4;  // cv drawing with 1/16 pixel positions
constexpr float kSubpixel = 1 << kSubpixelBits;
// Above this zoom, image pixels are shown as blocks so points can be placed on them.
constexpr float kNearestZoom = 2.f;

const cv::Scalar kGroupColour[kNumPointGroups] = {
    {0, 220, 255},   // jaw: yellow
    {0, 140, 255},   // right brow: orange
    {0, 140, 255},   // left brow
    {80, 220, 80},   // nose: green
    {255, 220, 0},   // right eye: cyan
    {255, 220, 0},   // left eye
    {200, 80, 255},  // mouth: pink
};
const cv::Scalar kPupilColour{60, 60, 255};
// The neutral face's points, shown under a keyframe's for reference.
const cv::Scalar kNeutralGhost{150, 150, 150};
// The matte brush's view: the background tinted magenta, half strength.
const cv::Scalar kMatteTint{200, 0, 200};
constexpr double kMatteTintAlpha = 0.5;
const cv::Scalar kWhite{255, 255, 255};
const cv::Scalar kBackground{40, 40, 40};

// The contours drawn between points, closed or not.
struct Contour {
  PointRange points;
  bool closed;
};
constexpr Contour kContours[] = {
    {landmark::kJaw, false},       {landmark::kRightBrow, false}, {landmark::kLeftBrow, false},
    {landmark::kNoseBridge, false}, {landmark::kNostrils, false},  {landmark::kRightEye, true},
    {landmark::kLeftEye, true},    {landmark::kOuterLips, true},  {landmark::kInnerLips, true}};

cv::Point fixed(cv::Point2f screen) {
  // Screen coordinates are at pixel corners; cv draws at pixel centres.
  return {static_cast<int>(std::lround((screen.x - 0.5f) * kSubpixel)),
          static_cast<int>(std::lround((screen.y - 0.5f) * kSubpixel))};
}

void text(cv::Mat& img, const std::string& s, cv::Point at, const cv::Scalar& colour) {
  cv::putText(img, s, at + cv::Point(1, 1), cv::FONT_HERSHEY_SIMPLEX, kFontScale, {0, 0, 0}, 2,
              cv::LINE_AA);
  cv::putText(img, s, at, cv::FONT_HERSHEY_SIMPLEX, kFontScale, colour, 1, cv::LINE_AA);
}

}  // namespace

const std::vector<std::string>& Editor::key_help() {
  static const std::vector<std::string> lines = {
      "left-drag a point      move it (Shift: move its whole group: jaw, brow, nose, eye, mouth)",
      "left-drag elsewhere    pan (also middle-drag)",
      "right-click            put the nearest eye's pupil there",
      "wheel over a pupil     pupil radius; elsewhere zoom (Ctrl+wheel: always zoom)",
      "arrow keys             nudge the selected point 1 px (Ctrl: 10 px, Shift: its group)",
      "Tab / Shift+Tab        select the next / previous point",
      "s                      save the avatar package",
      "z / y                  undo / redo (also Ctrl+Z, Ctrl+Shift+Z)",
      "+ / -  f               zoom in / out, fit the image to the window",
      "m  n                   show or hide the contour lines, all point numbers",
      "b                      matte brush on / off: left-drag adds to the person, right-drag",
      "                       removes, wheel: brush size (Ctrl+wheel: zoom), middle-drag: pan",
      "k / Shift+k            edit the next / previous expression keyframe (joy, surprise, ...)",
      "                       or the neutral face; a new keyframe starts as the neutral points",
      "x                      remove the keyframe shown (back to the neutral points)",
      "h                      this help",
      "q / Esc                quit (twice with unsaved changes)",
  };
  return lines;
}

Editor::Editor(Annotation annotation, EditorOptions options, cv::Size window)
    : annotation_(std::move(annotation)), options_(std::move(options)), window_(window) {
  view_ = View::fit(annotation_.image_size(), image_area(), kMaxFitZoom);
  status_ = "h: help";
}

cv::Size Editor::preferred_window(cv::Size image, cv::Size max_window) {
  const cv::Size area(max_window.width, std::max(1, max_window.height - kStatusBarPx));
  View v = View::fit(image, area);
  const int longer = std::max(image.width, image.height);
  if (v.zoom >= 1.f && longer > 0) {
    // Whole image pixels per screen pixel keep a small avatar's pixels crisp.
    const float want = std::clamp(std::floor(static_cast<float>(kMinWindowSide) / longer), 1.f, kMaxFitZoom);
    v = View::fit(image, area, want);
    v.zoom = std::max(1.f, std::floor(v.zoom));
  }
  return {std::max(1, static_cast<int>(std::lround(image.width * v.zoom))),
          std::max(1, static_cast<int>(std::lround(image.height * v.zoom))) + kStatusBarPx};
}

cv::Size Editor::image_area() const {
  return {window_.width, std::max(1, window_.height - kStatusBarPx)};
}

void Editor::say(std::string line) {
  status_ = line;
  messages_.push_back(std::move(line));
}

std::vector<std::string> Editor::take_messages() {
  std::vector<std::string> out;
  out.swap(messages_);
  return out;
}

bool Editor::on_resize(cv::Size window) {
  if (window == window_ || window.width <= 0 || window.height <= 0) return false;
  window_ = window;
  if (view_fitted_) view_ = View::fit(annotation_.image_size(), image_area(), kMaxFitZoom);
  return true;
}

bool Editor::on_mouse_move(cv::Point2f screen) {
  const cv::Point2f last = cursor_;
  cursor_ = screen;
  if (annotation_.painting()) {
    annotation_.paint_matte(view_.to_image(screen), brush_radius_);
    return true;
  }
  if (brush_ && !panning_) return true;  // the brush outline follows the cursor
  if (annotation_.dragging()) {
    annotation_.drag_to(view_.to_image(screen));
    return true;
  }
  if (panning_) {
    view_.pan(screen - last);
    view_fitted_ = false;
    return true;
  }
  const int h = annotation_.hit_test(screen, view_, options_.pick_radius_px);
  if (h == hovered_) return false;
  hovered_ = h;
  return true;
}

bool Editor::on_mouse_button(EditorButton button, bool press, EditorMods mods) {
  if (!press) {
    if (annotation_.painting()) {
      annotation_.end_matte_stroke();
      return true;
    }
    if (annotation_.dragging()) {
      annotation_.end_drag();
      return true;
    }
    panning_ = false;
    return false;
  }
  quit_armed_ = false;
  if (brush_ && button != EditorButton::kMiddle) {
    const bool add = button == EditorButton::kLeft;
    annotation_.begin_matte_stroke(add);
    annotation_.paint_matte(view_.to_image(cursor_), brush_radius_);
    status_ = add ? "matte: adding to the person" : "matte: removing from the person";
    return true;
  }
  if (button == EditorButton::kRight) {
    const int eye = annotation_.set_pupil(view_.to_image(cursor_));
    if (eye < 0) {
      status_ = "pupils belong to the neutral face: press k until it shows 'neutral'";
      return true;
    }
    const Pupil& p = annotation_.pupil(eye);
    status_ = fmt::format("{} pupil at ({:.1f}, {:.1f})", eye == 0 ? "right" : "left", p.centre.x,
                          p.centre.y);
    return true;
  }
  const int hit = button == EditorButton::kLeft
                      ? annotation_.hit_test(cursor_, view_, options_.pick_radius_px)
                      : -1;
  if (hit >= 0) {
    selected_ = hit;
    annotation_.begin_drag(hit, view_.to_image(cursor_), mods.shift);
    status_ = mods.shift ? fmt::format("moving the {}", group_name(group_of(hit)))
                         : fmt::format("point {} ({})", hit, group_name(group_of(hit)));
  } else {
    panning_ = true;
  }
  return true;
}

bool Editor::on_scroll(float steps, EditorMods mods) {
  if (steps == 0) return false;
  quit_armed_ = false;
  if (brush_ && !mods.ctrl) {
    brush_radius_ = std::clamp(brush_radius_ * std::pow(kRadiusStep, steps), kMinBrushRadiusPx,
                               kMaxBrushRadiusPx);
    status_ = fmt::format("brush radius {:.1f} px", brush_radius_);
    return true;
  }
  const int eye = mods.ctrl ? -1 : annotation_.pupil_hit_test(cursor_, view_, options_.pick_radius_px);
  if (eye >= 0) {
    annotation_.set_pupil_radius(eye, annotation_.pupil(eye).radius * std::pow(kRadiusStep, steps));
    status_ = fmt::format("{} pupil radius {:.1f} px", eye == 0 ? "right" : "left",
                          annotation_.pupil(eye).radius);
    return true;
  }
  view_.zoom_about(cursor_, std::pow(kZoomStep, steps));
  view_fitted_ = false;
  status_ = fmt::format("zoom {:.0f} %", view_.zoom * 100);
  return true;
}

void Editor::save() {
  auto r = annotation_.save(options_.target, options_.force);
  if (!r) {
    say(r.error().message);
    return;
  }
  say(fmt::format("saved {}", r->string()));
}

void Editor::request_quit() {
  if (!annotation_.dirty() || quit_armed_) {
    quit_ = true;
    return;
  }
  quit_armed_ = true;
  say("unsaved changes: press q again to quit without saving, or s to save");
}

void Editor::step_layer(int direction) {
  const std::vector<std::string> layers = annotation_.layers();
  const auto at = std::find(layers.begin(), layers.end(), annotation_.layer());
  const int n = static_cast<int>(layers.size());
  const int i = at == layers.end() ? 0 : static_cast<int>(at - layers.begin());
  (void)annotation_.select_layer(layers[static_cast<std::size_t>(((i + direction) % n + n) % n)]);
  if (annotation_.layer().empty()) {
    status_ = "neutral face";
  } else if (annotation_.layer_exists()) {
    status_ = fmt::format("keyframe '{}': move the points to the expression", annotation_.layer());
  } else {
    status_ = fmt::format("keyframe '{}' (new): the neutral points until you move one",
                          annotation_.layer());
  }
}

bool Editor::on_close_request() {
  request_quit();
  return true;
}

bool Editor::on_key(EditorKey key, EditorMods mods) {
  if (key == EditorKey::kQ || key == EditorKey::kEscape) {
    request_quit();
    return true;
  }
  if (key == EditorKey::kOther) return false;
  quit_armed_ = false;
  const cv::Point2f centre(0.5f * image_area().width, 0.5f * image_area().height);
  const float step = mods.ctrl ? kNudgeLargePx : kNudgePx;
  auto nudge = [&](cv::Point2f d) {
    if (selected_ < 0) {
      status_ = "select a point first (click it or press Tab)";
      return;
    }
    annotation_.nudge(selected_, d * step, mods.shift);
    const cv::Point2f p = annotation_.point(selected_);
    status_ = fmt::format("point {} at ({:.1f}, {:.1f})", selected_, p.x, p.y);
  };
  switch (key) {
    case EditorKey::kS: save(); break;
    case EditorKey::kZ:
      if (mods.ctrl && mods.shift) {
        status_ = annotation_.redo() ? "redone" : "nothing to redo";
      } else {
        status_ = annotation_.undo() ? "undone" : "nothing to undo";
      }
      break;
    case EditorKey::kY: status_ = annotation_.redo() ? "redone" : "nothing to redo"; break;
    case EditorKey::kH:
      show_help_ = !show_help_;
      if (show_help_) {
        for (const auto& l : key_help()) messages_.push_back(l);
      }
      break;
    case EditorKey::kM: show_mesh_ = !show_mesh_; break;
    case EditorKey::kN: show_numbers_ = !show_numbers_; break;
    case EditorKey::kB:
      if (annotation_.painting()) annotation_.end_matte_stroke();
      brush_ = !brush_;
      status_ = brush_ ? "matte brush: left-drag adds, right-drag removes, wheel: size; b: back to points"
                       : "points";
      break;
    case EditorKey::kK: step_layer(mods.shift ? -1 : 1); break;
    case EditorKey::kX:
      if (annotation_.layer().empty()) {
        status_ = "the neutral face has no keyframe to remove: press k to show one";
      } else if (annotation_.remove_keyframe()) {
        status_ = fmt::format("keyframe '{}' removed (z brings it back)", annotation_.layer());
      } else {
        status_ = fmt::format("keyframe '{}' is not made yet: nothing to remove", annotation_.layer());
      }
      break;
    case EditorKey::kF:
      view_ = View::fit(annotation_.image_size(), image_area(), kMaxFitZoom);
      view_fitted_ = true;
      break;
    case EditorKey::kPlus:
    case EditorKey::kMinus:
      view_.zoom_about(centre, key == EditorKey::kPlus ? kZoomStep : 1.f / kZoomStep);
      view_fitted_ = false;
      status_ = fmt::format("zoom {:.0f} %", view_.zoom * 100);
      break;
    case EditorKey::kTab:
      selected_ = selected_ < 0 ? 0 : (selected_ + (mods.shift ? 67 : 1)) % kNumPoints;
      status_ = fmt::format("point {} ({})", selected_, group_name(group_of(selected_)));
      break;
    case EditorKey::kLeft: nudge({-1, 0}); break;
    case EditorKey::kRight: nudge({1, 0}); break;
    case EditorKey::kUp: nudge({0, -1}); break;
    case EditorKey::kDown: nudge({0, 1}); break;
    default: return false;
  }
  return true;
}

cv::Mat Editor::render() const {
  cv::Mat out(window_, CV_8UC3, kBackground);
  const cv::Mat& img = annotation_.avatar().image;
  // Image pixel centre p sits at screen (p + 0.5) * zoom + offset; output pixel j's centre
  // at j + 0.5: j = zoom * p + 0.5 * zoom + offset - 0.5.
  const double z = view_.zoom;
  const cv::Matx23d m(z, 0, 0.5 * z + view_.offset.x - 0.5, 0, z, 0.5 * z + view_.offset.y - 0.5);
  cv::warpAffine(img, out, m, window_, view_.zoom >= kNearestZoom ? cv::INTER_NEAREST : cv::INTER_LINEAR,
                 cv::BORDER_CONSTANT, kBackground);

  const cv::Mat& matte = annotation_.avatar().matte;
  if (brush_ && !matte.empty()) {
    // The background (matte 0) tinted, the person (255) as it is; the brush's outline.
    cv::Mat a;
    cv::warpAffine(matte, a, m, window_, view_.zoom >= kNearestZoom ? cv::INTER_NEAREST : cv::INTER_LINEAR,
                   cv::BORDER_CONSTANT, cv::Scalar(255));
    cv::Mat tint(window_, CV_8UC3, kMatteTint), w, inv;
    cv::cvtColor(255 - a, inv, cv::COLOR_GRAY2BGR);
    inv.convertTo(w, CV_32FC3, kMatteTintAlpha / 255.0);
    cv::Mat o, t;
    out.convertTo(o, CV_32FC3);
    tint.convertTo(t, CV_32FC3);
    cv::Mat blended = o.mul(cv::Scalar::all(1.0) - w) + t.mul(w);
    blended.convertTo(out, CV_8UC3);
  }
  auto at = [&](int i) { return view_.to_screen(annotation_.point(i)); };
  const bool keyframe = !annotation_.layer().empty();
  if (keyframe) {
    // The neutral points beneath, so the expression's change from them shows.
    for (int i = 0; i < kNumPoints; ++i) {
      cv::circle(out, fixed(view_.to_screen(annotation_.neutral_point(i))),
                 static_cast<int>(2 * kSubpixel), kNeutralGhost, 1, cv::LINE_AA, kSubpixelBits);
    }
  }
  if (show_mesh_) {
    for (const Contour& c : kContours) {
      const cv::Scalar col = kGroupColour[static_cast<int>(group_of(c.points.first))] * 0.7;
      for (int i = c.points.first; i < c.points.last(); ++i) {
        cv::line(out, fixed(at(i)), fixed(at(i + 1)), col, 1, cv::LINE_AA, kSubpixelBits);
      }
      if (c.closed) {
        cv::line(out, fixed(at(c.points.last())), fixed(at(c.points.first)), col, 1, cv::LINE_AA,
                 kSubpixelBits);
      }
    }
  }
  for (int i = 0; i < kNumPoints; ++i) {
    const cv::Scalar col = kGroupColour[static_cast<int>(group_of(i))];
    const cv::Point c = fixed(at(i));
    if (i == selected_) {
      cv::circle(out, c, static_cast<int>((kSelectedRadiusPx + 1) * kSubpixel), kWhite, 2, cv::LINE_AA,
                 kSubpixelBits);
    }
    cv::circle(out, c, static_cast<int>((i == selected_ ? kSelectedRadiusPx : kPointRadiusPx) * kSubpixel),
               col, cv::FILLED, cv::LINE_AA, kSubpixelBits);
    if (i == hovered_ && i != selected_) {
      cv::circle(out, c, static_cast<int>((kSelectedRadiusPx + 1) * kSubpixel), col, 1, cv::LINE_AA,
                 kSubpixelBits);
    }
    if (show_numbers_ || i == hovered_) {
      const cv::Point2f s = at(i);
      const std::string label = i == hovered_ ? fmt::format("{} {}", i, group_name(group_of(i)))
                                              : std::to_string(i);
      text(out, label, cv::Point(static_cast<int>(s.x) + 6, static_cast<int>(s.y) - 6),
           i == hovered_ ? kWhite : col);
    }
  }

  // Pupils over the eye points: they are what is adjusted there (on the neutral face).
  for (int e = 0; e < 2 && !keyframe; ++e) {
    const Pupil& p = annotation_.pupil(e);
    const cv::Point c = fixed(view_.to_screen(p.centre));
    const int r = std::max(1, static_cast<int>(std::lround(p.radius * view_.zoom * kSubpixel)));
    cv::circle(out, c, r, kPupilColour, 1, cv::LINE_AA, kSubpixelBits);
    const int k = static_cast<int>(3 * kSubpixel);
    cv::line(out, c - cv::Point(k, 0), c + cv::Point(k, 0), kPupilColour, 1, cv::LINE_AA, kSubpixelBits);
    cv::line(out, c - cv::Point(0, k), c + cv::Point(0, k), kPupilColour, 1, cv::LINE_AA, kSubpixelBits);
  }
  if (brush_ && cursor_.x >= 0) {
    cv::circle(out, fixed(cursor_), std::max(1, static_cast<int>(brush_radius_ * view_.zoom * kSubpixel)),
               kWhite, 1, cv::LINE_AA, kSubpixelBits);
  }
  const int bar_y = window_.height - kStatusBarPx;
  cv::rectangle(out, cv::Rect(0, bar_y, window_.width, kStatusBarPx), {20, 20, 20}, cv::FILLED);
  const cv::Size s = annotation_.image_size();
  const std::string layer =
      keyframe ? fmt::format("[{}{}]", annotation_.layer(), annotation_.layer_exists() ? "" : ", new")
               : std::string("[neutral]");
  std::string line = fmt::format("{} {}x{} {}  {:.0f}%  {}{}", annotation_.avatar().name, s.width,
                                 s.height, layer, view_.zoom * 100,
                                 annotation_.dirty() ? "* unsaved  " : "", status_);
  text(out, line, cv::Point(6, bar_y + 15), kWhite);

  if (show_help_) {
    const int line_h = 16;
    const cv::Rect box(10, 10, std::min(window_.width - 20, 620),
                       line_h * static_cast<int>(key_help().size()) + 12);
    cv::Mat roi = out(box & cv::Rect(0, 0, window_.width, window_.height));
    roi *= 0.3;
    for (size_t i = 0; i < key_help().size(); ++i) {
      text(out, key_help()[i], cv::Point(18, 24 + line_h * static_cast<int>(i)), kWhite);
    }
  }
  return out;
}

Result<void> EditorOptions::validate() const {
  return OptionCheck("annotation editor options")
      .require(!target.empty(), "target is empty: name the package folder that 's' saves to")
      .above_up_to("pick_radius_px", pick_radius_px, 0, 200)
      .result();
}

}  // namespace guise::avatar
