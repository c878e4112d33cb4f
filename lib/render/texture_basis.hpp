#pragma once

#include <array>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include <opencv2/core.hpp>

#include "avatar/avatar.hpp"
#include "core/result.hpp"

namespace guise::render {

/// \brief Number of shape parameters p that drive the texture basis (eq. 17's K).
inline constexpr int kTextureParams = 5;

/// \brief Shape parameters p of eq. 17: expression measures of a 68-point shape minus
/// those of the same face's neutral shape. Each measure is a distance in units of the
/// outer-eye-corner distance, measured along or across the eye line, so it does not
/// change with the face's position, size or roll.
using TextureParams = std::array<float, kTextureParams>;

/// \brief The measures' names, in order: mouth_open, mouth_width, brow_raise, eye_open,
/// mouth_corners_up.
const std::array<std::string_view, kTextureParams>& texture_param_names();

/// \brief The expression measures of \p points (iBUG-68, any pixel frame).
TextureParams expression_measures(const avatar::Landmarks& points);

/// \brief p of eq. 17: measures of \p points minus the measures \p neutral.
TextureParams texture_params(const avatar::Landmarks& points, const TextureParams& neutral);

/// \brief The generic texture basis of §VI-A: a grayscale texture change per unit of
/// each shape parameter (A_k of eq. 17), in a shape-normalised reference frame (a small
/// square grid holding a neutral face) over a triangulation of the 68 points.
///
/// Learned by least squares (eq. 18) from the registry clip's frames against the same
/// subject's neutral; zero outside the face, inside the inner lips (the oral cavity is
/// composited separately, §VI-C) and inside the eyes (gaze, §VI-B).
struct TextureBasis {
  int size = 0;                              ///< side of the reference grid, pixels
  avatar::Landmarks reference;               ///< the 68 points in the grid
  std::vector<std::array<int, 3>> triangles; ///< over the 68 points
  std::array<cv::Mat, kTextureParams> modes; ///< CV_32F size x size, grey levels per unit p
};

/// \brief One training frame: grayscale image and its tracked 68 points.
struct TextureSample {
  cv::Mat gray;
  avatar::Landmarks points;
};

/// \brief The registry clip's frames from this index on are held out (the failure detector
/// holds out the same ones).
inline constexpr int kTextureHeldOutFrom = 90;

/// \brief Training and held-out samples.
struct TextureSplit {
  std::vector<TextureSample> train, held_out;
};

/// \brief The tracked frames (in clip order; anything with gray, points and ok, such as
/// track::TrackedFrame) split at kTextureHeldOutFrom; frames the tracker lost are left out.
template <class Frames>
TextureSplit texture_training_split(const Frames& frames) {
  TextureSplit s;
  int i = 0;
  for (const auto& f : frames) {
    if (f.ok) (i >= kTextureHeldOutFrom ? s.held_out : s.train).push_back({f.gray, f.points});
    ++i;
  }
  return s;
}

/// \brief Figures of one training run.
struct TextureTrainingReport {
  int train_frames = 0, held_out_frames = 0;
  std::vector<int> neutral_frames;  ///< indices into the training samples
  /// Held-out mean squared texture difference to the neutral (grey levels^2, inside the
  /// basis' support) with no texture model, and what is left after the model's prediction.
  double held_out_mse_zero = 0, held_out_mse_model = 0;
  double train_mse_zero = 0, train_mse_model = 0;
  /// 1 - model / zero on the held-out frames: the fraction of the texture change explained.
  double held_out_explained() const {
    return held_out_mse_zero > 0 ? 1 - held_out_mse_model / held_out_mse_zero : 0;
  }
};

/// \brief Side of the reference grid the tool trains at. The clip's face is ~44 px wide,
/// so a finer grid would only interpolate.
inline constexpr int kTextureGrid = 64;

/// \brief Learns the basis (eq. 18) from \p train, evaluates on \p held_out. The neutral
/// is the mean of the training frames closest to the subject's calm, mouth-closed shape.
/// Deterministic. Frames are photometrically normalised (mean and spread inside the face)
/// first, so the clip's lighting changes do not enter the basis.
TextureBasis train_texture_basis(const std::vector<TextureSample>& train,
                                 const std::vector<TextureSample>& held_out,
                                 TextureTrainingReport* report = nullptr,
                                 int grid = kTextureGrid);

/// \brief The basis' text form (fixed precision, so a rebuild is byte-identical).
std::string serialize_texture_basis(const TextureBasis& basis);
/// \brief Parses serialize_texture_basis()'s text; errors name origin:line.
Result<TextureBasis> parse_texture_basis(const std::string& text, const std::string& origin);
/// \brief Reads and parses \p path.
Result<TextureBasis> load_texture_basis(const std::filesystem::path& path);

/// \brief Eq. 17 at run time for one avatar: the basis warped once to the avatar's framed
/// neutral shape (set_avatar time, allocates), then per frame sum_k w p_k A_k added to the
/// avatar's texture, the same amount to B, G and R, inside the face only.
///
/// apply() is allocation-free after prepare(). One thread at a time.
class TextureSynth {
 public:
  /// \brief Warps \p basis to \p framed (the avatar's 68 points in the texture, output
  /// pixels) for a texture of \p frame size. An empty basis disables the synth.
  void prepare(const TextureBasis& basis, const avatar::Landmarks& framed, cv::Size frame);
  /// \brief Writes \p texture plus the predicted change for \p target into \p textured
  /// inside box() (\p textured equals \p texture elsewhere and is the caller's copy).
  /// \return false, writing nothing, when \p weight is 0, the synth is empty or the
  /// expression is neutral: then \p texture is what should be rendered.
  bool apply(const avatar::Landmarks& target, float weight, const cv::Mat& texture,
             cv::Mat& textured);
  /// \brief Where apply() writes, in texture pixels (empty when disabled).
  cv::Rect box() const { return box_; }
  bool empty() const { return box_.empty(); }
  const TextureParams& neutral() const { return neutral_; }
  /// \brief p of the last apply() call.
  const TextureParams& last_params() const { return last_; }

 private:
  cv::Rect box_;
  int step_ = 1;                        // the modes are kept at 1/step_ of the texture
  struct Tap {
    int i0, i1;
    float w;
  };
  std::array<cv::Mat, kTextureParams> modes_;  // CV_32F, box_ / step_
  cv::Mat low_;                                 // CV_32F, box_ / step_: sum_k w p_k A_k
  std::vector<float> row_;                      // one up-sampled row of low_
  std::vector<Tap> xtaps_, ytaps_;              // low_ -> box_ bilinear taps
  TextureParams neutral_{};
  TextureParams last_{};
};

}  // namespace guise::render
