#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "core/result.hpp"
#include "avatar/annotation.hpp"

namespace guise::avatar {

/// \brief The keys the annotation window reacts to (toolkit-neutral).
enum class EditorKey {
  kOther, kS, kQ, kEscape, kZ, kY, kH, kM, kN, kF, kB, kK, kX, kTab, kPlus, kMinus,
  kLeft, kRight, kUp, kDown,
};

/// \brief Modifier keys held during an event.
struct EditorMods {
  bool shift = false;
  bool ctrl = false;
};

enum class EditorButton { kLeft, kRight, kMiddle };

/// \brief Options of the annotation window.
struct EditorOptions {
  std::filesystem::path target;  ///< package folder that 's' saves to
  bool force = false;            ///< replace an existing package at \c target
  float pick_radius_px = 10.f;   ///< how near (screen pixels) a click must be to a point
  /// \brief What is wrong with these options (the first problem found), or nothing.
  Result<void> validate() const;
};

/// \brief The behaviour of `guisectl annotate`'s window, without the window: mouse and key
/// events in, an Annotation edited, and a BGR picture of the window out. The GLFW front end
/// only forwards events and shows render(). Every event handler returns whether the
/// picture changed. Not thread-safe.
class Editor {
 public:
  /// \brief Height of the status line at the bottom of the window, pixels.
  static constexpr int kStatusBarPx = 22;

  /// \brief \p window: the window's size in screen pixels (status line included).
  Editor(Annotation annotation, EditorOptions options, cv::Size window);

  /// \brief The window size that shows \p image whole at an integer zoom, enlarged until its
  /// longer side reaches kMinWindowSide (small avatars), or at the zoom that fits
  /// \p max_window (large ones); status line included.
  static cv::Size preferred_window(cv::Size image, cv::Size max_window);
  static constexpr int kMinWindowSide = 640;
  /// \brief The largest zoom that fitting the image to the window uses.
  static constexpr float kMaxFitZoom = 8.f;

  bool on_resize(cv::Size window);
  bool on_mouse_move(cv::Point2f screen);
  bool on_mouse_button(EditorButton button, bool press, EditorMods mods);
  /// \brief \p steps: wheel notches, positive away from the user.
  bool on_scroll(float steps, EditorMods mods);
  bool on_key(EditorKey key, EditorMods mods);
  /// \brief The window's close button: quits like 'q'.
  bool on_close_request();

  /// \brief Whether the user has asked to quit (and confirmed it if there were unsaved
  /// changes).
  bool quit_requested() const { return quit_; }
  /// \brief The picture of the whole window, BGR, window-sized.
  cv::Mat render() const;
  /// \brief Lines for the terminal since the last call (saves, errors, help).
  std::vector<std::string> take_messages();

  const Annotation& annotation() const { return annotation_; }
  const View& view() const { return view_; }
  int selected() const { return selected_; }
  int hovered() const { return hovered_; }
  bool help_shown() const { return show_help_; }
  /// \brief Whether the matte brush is on ('b'), and its radius in image pixels.
  bool brush() const { return brush_; }
  float brush_radius() const { return brush_radius_; }

  /// \brief The mouse and key bindings, one per line (the help overlay and --help).
  static const std::vector<std::string>& key_help();

  /// \brief Zoom factor per wheel notch, and pupil radius factor per notch.
  static constexpr float kZoomStep = 1.25f;
  static constexpr float kRadiusStep = 1.1f;
  /// \brief Arrow-key nudge in image pixels (with Ctrl: kNudgeLargePx).
  static constexpr float kNudgePx = 1.f;
  static constexpr float kNudgeLargePx = 10.f;
  /// \brief The matte brush's starting radius and its bounds, image pixels.
  static constexpr float kBrushRadiusPx = 8.f;
  static constexpr float kMinBrushRadiusPx = 1.f;
  static constexpr float kMaxBrushRadiusPx = 400.f;

 private:
  cv::Size image_area() const;
  void say(std::string line);
  void save();
  void request_quit();
  void step_layer(int direction);

  Annotation annotation_;
  EditorOptions options_;
  cv::Size window_;
  View view_;
  bool view_fitted_ = true;  // refit on resize until the user zooms or pans
  cv::Point2f cursor_{-1, -1};
  int selected_ = -1;
  int hovered_ = -1;
  bool panning_ = false;
  bool quit_ = false;
  bool quit_armed_ = false;  // 'q' once with unsaved changes
  bool show_help_ = false;
  bool show_mesh_ = true;
  bool show_numbers_ = false;
  bool brush_ = false;
  float brush_radius_ = kBrushRadiusPx;
  std::string status_;
  std::vector<std::string> messages_;
};

}  // namespace guise::avatar
