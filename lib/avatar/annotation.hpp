#pragma once

#include <array>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>

#include "avatar/avatar.hpp"
#include "core/result.hpp"

namespace guise::track {
class Aligner;
}

namespace guise::avatar {

/// \brief The iBUG-68 point groups the annotation tool colours and moves together.
enum class PointGroup { kJaw, kRightBrow, kLeftBrow, kNose, kRightEye, kLeftEye, kMouth };
inline constexpr int kNumPointGroups = 7;

/// \brief The group of landmark \p index (0-67).
PointGroup group_of(int index);
/// \brief The landmarks of \p g.
PointRange group_range(PointGroup g);
/// \brief "jaw", "right brow", ... (the avatar's right: image left).
const char* group_name(PointGroup g);

/// \brief Pupils at the eye-landmark centres, radius 20 % of the corner distance (a typical
/// iris spans about 40 % of the eye's width). [0]: points 36-41, [1]: 42-47.
std::array<Pupil, 2> pupils_from_eyes(const Landmarks& l);

/// \brief The mean 68-point face of the 3D shape model (models/shape_model.txt) seen
/// frontally: its x and y, in model millimetres. \p model_dir empty: track::default_model_dir().
Result<Landmarks> frontal_template(const std::filesystem::path& model_dir = {});

/// \brief Places \p tmpl (any units, y down) in an image of \p size: scaled uniformly and
/// centred in \p box if given (the template's bounding box fitted inside it), otherwise
/// centred in the image with its larger side \p face_fraction of the shorter image side.
/// Points are clamped into the image.
Landmarks place_template(const Landmarks& tmpl, cv::Size size,
                         const std::optional<cv::Rect2f>& box = std::nullopt,
                         float face_fraction = 0.5f);

/// \brief Where the first annotation came from.
enum class PlacementSource { kFace, kTemplate, kBox };

/// \brief A starting annotation and how it was made.
struct Placement {
  Landmarks landmarks;
  std::array<Pupil, 2> pupils;
  PlacementSource source = PlacementSource::kTemplate;
  std::string note;  ///< one line for the user: what was done and why
};

/// \brief The first annotation of \p bgr: the fitted template in \p box if given; else, with
/// an \p aligner, the tracker's 68 points of the largest face (import_avatar's procedure);
/// else, or when no face is found, the template centred with the face at half the shorter
/// side. Never fails for a valid image: a missed face only changes the note.
Result<Placement> initial_placement(const cv::Mat& bgr, const Landmarks& tmpl,
                                    const track::Aligner* aligner,
                                    const std::optional<cv::Rect2f>& box = std::nullopt);

/// \brief Maps image pixels to window (screen) pixels: screen = (image + 0.5) * zoom +
/// offset, image coordinates with the origin at the top-left pixel centre (avatar.json's
/// convention) and screen coordinates at the window's top-left corner (GLFW's cursor).
struct View {
  float zoom = 1.f;           ///< screen pixels per image pixel
  cv::Point2f offset{0, 0};   ///< screen position of the image's top-left corner

  cv::Point2f to_screen(cv::Point2f image) const;
  cv::Point2f to_image(cv::Point2f screen) const;
  /// \brief The largest zoom (at most \p max_zoom) showing all of \p image in \p window,
  /// centred.
  static View fit(cv::Size image, cv::Size window, float max_zoom = 1.f);
  /// \brief Multiplies the zoom by \p factor (clamped to [kMinZoom, kMaxZoom]) keeping the
  /// image point under \p screen in place.
  void zoom_about(cv::Point2f screen, float factor);
  /// \brief Moves the image by \p delta screen pixels.
  void pan(cv::Point2f delta) { offset += delta; }

  static constexpr float kMinZoom = 0.05f;
  static constexpr float kMaxZoom = 32.f;
};

/// \brief The expressions the annotation window offers keyframes for, besides the ones an
/// avatar already has: the six basic ones.
const std::vector<std::string>& basic_expressions();

/// \brief An avatar being annotated by hand: the 68 points and both pupils, and the 68
/// points of each expression keyframe, with undo and redo, validation and atomic saving as
/// a package. GUI-free; the `guisectl annotate` window only maps input to these calls.
/// Not thread-safe.
///
/// The points edited are those of one layer at a time: the neutral face (the avatar's
/// landmarks and pupils) or one keyframe. A keyframe the avatar does not have yet shows
/// the neutral points, and the first edit of them creates it (so only keyframes that
/// differ from the neutral are ever saved); pupils belong to the neutral layer.
class Annotation {
 public:
  /// \brief Starts from \p avatar (its image must be 8-bit BGR); everything else in it
  /// (keyframes, background, author, ...) is kept and saved. \p source_package: the folder
  /// it was loaded from, which save() may replace without \c force (empty for a new one).
  static Result<Annotation> create(Avatar avatar, std::filesystem::path source_package = {});

  const Avatar& avatar() const { return avatar_; }
  cv::Size image_size() const { return avatar_.image.size(); }
  /// \brief Landmark \p index of the layer being edited.
  cv::Point2f point(int index) const;
  /// \brief Landmark \p index of the neutral face.
  cv::Point2f neutral_point(int index) const;
  const Pupil& pupil(int eye) const { return avatar_.pupils[eye]; }

  /// \brief The keyframe being edited, or "" for the neutral face.
  const std::string& layer() const { return layer_; }
  /// \brief Edits keyframe \p name from now on ("" or "neutral": the neutral face). A
  /// name the avatar has no keyframe for is accepted: its first edit creates it from the
  /// neutral points. Refused (the layer unchanged) when \p name is not a keyframe name.
  Result<void> select_layer(const std::string& name);
  /// \brief Whether the layer being edited exists: the neutral face, or a keyframe the
  /// avatar has (false for one not edited yet).
  bool layer_exists() const;
  /// \brief Removes the keyframe being edited (one undo step); its points then show the
  /// neutral ones again. False when the neutral face is edited or the keyframe is new.
  bool remove_keyframe();
  /// \brief The neutral layer, the avatar's keyframes in order, then the basic
  /// expressions it has none for: what the window steps through.
  std::vector<std::string> layers() const;

  /// \brief The landmark nearest \p screen within \p radius_px screen pixels, or -1.
  /// Ties go to the lower index.
  int hit_test(cv::Point2f screen, const View& view, float radius_px) const;
  /// \brief The eye (0: points 36-41, 1: 42-47) whose pupil circle, widened to
  /// \p radius_px screen pixels at least, contains \p screen; -1 if none.
  /// Always -1 while a keyframe is edited.
  int pupil_hit_test(cv::Point2f screen, const View& view, float radius_px) const;
  /// \brief The eye whose landmark centre is nearest \p image (0 or 1).
  int nearest_eye(cv::Point2f image) const;

  /// \brief Starts dragging landmark \p index (with its whole group if \p group; an eye
  /// group takes its pupil along) grabbed at image point \p grab. One undo step per drag.
  void begin_drag(int index, cv::Point2f grab, bool group);
  /// \brief Moves the dragged point so that it keeps its offset from the grab point, now
  /// at image point \p to; points stay inside the image.
  void drag_to(cv::Point2f to);
  /// \brief Ends the drag (a drag that moved nothing leaves no undo step).
  void end_drag();
  bool dragging() const { return drag_.has_value(); }

  /// \brief Moves landmark \p index (or its group) by \p delta image pixels; repeated
  /// nudges of the same target merge into one undo step.
  void nudge(int index, cv::Point2f delta, bool group);
  /// \brief Sets landmark \p index to \p p, unclamped (scripting and tests; invalid values
  /// are reported by validate()).
  void set_point(int index, cv::Point2f p);

  /// \brief Puts the pupil of the eye nearest \p image there; returns the eye (-1, and
  /// nothing changed, while a keyframe is edited: pupils belong to the neutral face).
  int set_pupil(cv::Point2f image);
  /// \brief Sets pupil \p eye's radius (image pixels, at least kMinPupilRadius); repeated
  /// changes of the same eye merge into one undo step.
  void set_pupil_radius(int eye, float radius);

  /// \brief Matte brush: starts a stroke that adds to (\p add) or removes from the
  /// foreground matte (Avatar::matte); one undo step per stroke. An avatar without a matte
  /// gets one computed first (compute_matte()).
  void begin_matte_stroke(bool add);
  /// \brief Paints a disc of \p radius image pixels at \p image, joined to the stroke's
  /// previous disc.
  void paint_matte(cv::Point2f image, float radius);
  /// \brief Ends the stroke (one that changed nothing leaves no undo step).
  void end_matte_stroke();
  bool painting() const { return stroke_.has_value(); }

  bool can_undo() const { return !undo_.empty(); }
  bool can_redo() const { return !redo_.empty(); }
  bool undo();
  bool redo();

  /// \brief Whether the state differs from the one last saved (or loaded).
  bool dirty() const;

  /// \brief The checks load_package() makes: 68 finite points inside the image, not
  /// degenerate, for the face and every keyframe; pupil centres inside, radii positive and
  /// within the image. Errors name the JSON path and what to do.
  Result<void> validate() const;

  /// \brief validate()s, then saves an avatar package into folder \p package_dir (image
  /// copied as PNG + avatar.json, atomically: nothing is written on failure). An existing
  /// folder is replaced only with \p force or when it is the package this annotation was
  /// loaded from or last saved to. Returns the folder.
  Result<std::filesystem::path> save(const std::filesystem::path& package_dir, bool force);

  /// \brief Whether save(\p package_dir, \p force) may write there: a usable folder name,
  /// and not an existing folder unless \p force or it is own_package(). Writes nothing.
  Result<void> check_target(const std::filesystem::path& package_dir, bool force) const;

  /// \brief The package folder save() may replace without force (empty: none yet).
  const std::filesystem::path& own_package() const { return own_package_; }

  static constexpr float kMinPupilRadius = 0.5f;

 private:
  struct State {
    Landmarks landmarks;
    std::array<Pupil, 2> pupils;
    std::vector<Keyframe> keyframes;
    // Shared with avatar_.matte until a stroke starts, which paints on a copy: a recorded
    // state's matte is never painted over.
    cv::Mat matte;
    bool operator==(const State& o) const;
  };
  struct Stroke {
    bool add = true;
    bool has_last = false;
    cv::Point2f last;
    State before;
  };
  struct Drag {
    int index = 0;
    bool group = false;
    cv::Point2f grab_offset;  // point - grab
    State before;
  };

  explicit Annotation(Avatar a, std::filesystem::path source);
  State state() const;
  void restore(const State& s);
  /// Records the current state for undo unless \p tag continues the last change.
  void record(const std::string& tag);
  void move_target(int index, bool group, cv::Point2f delta);
  /// The points of the layer being edited, read-only (a new keyframe: the neutral ones).
  const Landmarks& points() const;
  /// ... for an edit: a new keyframe is created from the neutral points first.
  Landmarks& edit_points();

  Avatar avatar_;
  std::vector<State> undo_, redo_;
  std::string last_tag_;  // merge key of the last recorded change ("" = none)
  std::string layer_;  // "" the neutral face, else a keyframe's name
  std::optional<Drag> drag_;
  std::optional<Stroke> stroke_;
  State saved_;
  std::filesystem::path own_package_;
};

}  // namespace guise::avatar
