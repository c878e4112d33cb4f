#pragma once
// The quality benchmark's measurement (docs/rendering.md, "Quality"): an independent
// landmarker (plain dlib, none of the tracker's smoothing or re-initialisation) measures
// the same facial features on the driver's frames and on the rendered frames, and the
// per-feature Pearson correlation says how faithfully the avatar follows the driver.

#include <filesystem>
#include <memory>
#include <opencv2/core.hpp>
#include <vector>

#include "avatar/avatar.hpp"
#include "core/result.hpp"
#include "pipeline/pipeline.hpp"
#include "render/cpu_warper.hpp"
#include "render/framing.hpp"
#include "render/mesh.hpp"
#include "track/aligner.hpp"
#include "track/face_state.hpp"

namespace guise::eval {

/// \brief What the independent landmarker measures on one frame.
struct Features {
  bool found = false;
  cv::Rect box;                                    ///< detector box, frame pixels
  track::Shape2D points = track::Shape2D::Zero();  ///< frame pixels
  float mouth = 0;     ///< mean inner-lip gap (61-67, 62-66, 63-65) / eye-centre distance
  float eyes = 0;      ///< mean lid opening of both eyes (track::estimate_eye)
  float roll_deg = 0;  ///< angle of the eye-centre line, clockwise on screen
  float yaw = 0;       ///< 2D proxy: (|nose-jaw1| - |nose-jaw15|) / their sum
  /// Pupil (eq. 19) x in the eye-corner frame, towards image right, mean of both eyes.
  float gaze = 0;
  bool gaze_ok = false;
  float darkness = 0;  ///< mean 255 - grey inside the inner-lip polygon (60-67)
};

/// \brief The features of \p points (frame pixels) in \p gray (CV_8UC1): a pure function,
/// the same for driver and output frames.
Features features_of(const cv::Mat& gray, const track::Shape2D& points);

/// \brief Plain dlib: frontal_face_detector and the 68-point shape_predictor, largest
/// face. Frames are upscaled so the detector's 80 px window can see small faces (the
/// carphone face is about 44 px). Not thread-safe.
class Landmarker {
 public:
  static Result<std::unique_ptr<Landmarker>> load(
      const std::filesystem::path& predictor = track::kDefaultPredictorPath);
  ~Landmarker();
  /// \brief Features of the largest face in \p bgr (found = false when there is none).
  Features measure(const cv::Mat& bgr);

  struct Impl;
  explicit Landmarker(std::unique_ptr<Impl> impl);

 private:
  std::unique_ptr<Impl> impl_;
};

/// \brief Pearson correlation of \p a and \p b (equal length); 0 when either is constant
/// or fewer than 3 values are given.
double pearson(const std::vector<double>& a, const std::vector<double>& b);

/// \brief Per-feature correlations between driver and output over the frames where the
/// landmarker found both faces.
struct Scores {
  int frames = 0;  ///< output frames measured
  int found = 0;   ///< output frames with a face
  int paired = 0;  ///< frames with a face in both
  double mouth = 0, eyes = 0, roll = 0, yaw = 0;
  double gaze = 0;      ///< over frames where both pupils were weighed
  double darkness = 0;  ///< output mouth darkness against the DRIVER's mouth opening
  double found_fraction() const { return frames > 0 ? static_cast<double>(found) / frames : 0; }
};
Scores compare(const std::vector<Features>& driver, const std::vector<Features>& output);

/// \brief PSNR (dB) of the grey levels of \p a against \p b inside \p box (clipped).
double psnr(const cv::Mat& a, const cv::Mat& b, cv::Rect box);
/// \brief Mean SSIM (Wang et al. 2004: 11x11 Gaussian window, sigma 1.5, grey levels) of
/// \p a against \p b over \p box (clipped).
double ssim(const cv::Mat& a, const cv::Mat& b, cv::Rect box);
/// \brief PSNR and SSIM of a self-reenactment over the driver's face box, per frame with a
/// face and their means; also over the frames after the first (frame 0 is the avatar
/// itself, which a puppet may return untouched at psnr()'s 100 dB cap).
struct Reenactment {
  std::vector<int> frame;  ///< the frames measured (the driver shows a face)
  std::vector<double> psnr_db, ssim;
  double mean_psnr_db = 0, mean_ssim = 0;
  double mean_psnr_db_after_first = 0, mean_ssim_after_first = 0;
};
Reenactment reenactment(const std::vector<cv::Mat>& output, const std::vector<cv::Mat>& driver,
                        const std::vector<Features>& driver_features);

/// \brief Normalised cross-correlation of the grey patches of \p a and \p b at \p box
/// (clipped); 0 when either patch is flat.
double ncc(const cv::Mat& a, const cv::Mat& b, cv::Rect box);

/// \brief How much of \p bgr looks smeared: the share of pixels lying on a run of
/// kSmearRun pixels along one axis (rows or columns) that stays within kSmearFlat grey
/// levels while the picture varies across the run by at least kSmearAcross grey levels
/// per pixel of the run (the mean of |next - previous| across it). Stretched edge pixels
/// make exactly such runs; a real camera picture has few, a flat colour none.
inline constexpr int kSmearRun = 32;
inline constexpr int kSmearFlat = 2;
inline constexpr double kSmearAcross = 2.0;
double smear_share(const cv::Mat& bgr);

/// \brief The naive 2D puppet the benchmark compares against: the driver's landmark
/// deformation (relative to its first frame, pose removed by a similarity) added to the
/// avatar's landmarks, the driver's similarity pose applied, and the avatar image warped
/// per triangle. No 3D, no expression mapping, no gaze, no mouth interior.
class NaivePuppet {
 public:
  /// \brief Frames \p avatar into \p output like the renderer does.
  static Result<std::unique_ptr<NaivePuppet>> create(const avatar::Avatar& avatar, cv::Size output,
                                                     render::Framing framing);
  /// \brief Renders the avatar driven by \p driver, relative to \p driver_neutral (both in
  /// the driver's pixels).
  cv::Mat render(const track::Shape2D& driver_neutral, const track::Shape2D& driver);
  /// \brief The neutral framed avatar.
  const cv::Mat& neutral() const { return framed_; }

 private:
  NaivePuppet() = default;
  cv::Mat framed_;
  avatar::Landmarks points_;
  render::Mesh mesh_;
  render::CpuWarper warper_;
  std::vector<cv::Point2f> targets_;
};

/// \brief A clip replayed through the pipeline: the driver's frames and the rendered ones
/// (copies, one per input frame).
struct Replay {
  std::vector<cv::Mat> driver;
  std::vector<cv::Mat> output;
  /// Per frame, the stages between them, so a loss can be placed: the tracker's 68 points
  /// (camera pixels; tracked[i] false when it had no face) and the avatar shape the
  /// renderer was given (output pixels).
  std::vector<track::Shape2D> tracker_points;
  std::vector<bool> tracked;
  std::vector<track::Shape2D> shape_points;
};
/// \brief Replays \p clip (anything `replay:` opens) through a Pipeline built from
/// \p settings, showing \p avatar (or settings.avatar when null), with \p profile in use
/// when given: what `guisectl replay [--profile FILE]` does, without the sink.
Result<Replay> replay(const std::filesystem::path& clip, const pipeline::Settings& settings,
                      const avatar::Avatar* avatar = nullptr,
                      const pipeline::UserProfile* profile = nullptr);

/// \brief features_of() each frame's \p points in \p frames (frames where \p ok is false
/// are not found): the tracker's and the transfer's stages measured like the output.
std::vector<Features> features_of_points(const std::vector<cv::Mat>& frames,
                                         const std::vector<track::Shape2D>& points,
                                         const std::vector<bool>& ok);

/// \brief The landmarker's features of every frame.
std::vector<Features> measure_all(Landmarker& landmarker, const std::vector<cv::Mat>& frames);

/// \brief Renders the naive puppet for every driver frame: the first frame with a face is
/// the neutral; frames without a face repeat the last shape.
std::vector<cv::Mat> run_naive(NaivePuppet& puppet, const std::vector<Features>& driver);

/// \brief The driver's face box widened by \p margin of its size on each side (the
/// region the privacy check compares), scaled by \p scale into the output frame.
cv::Rect face_region(const Features& driver, double scale = 1.0, double margin = 0.0);

/// \brief A tight crop of the face with \p points in an image of \p size, as a passport
/// photo is cut: the landmarks' box with a tenth of its width on each side, a quarter of
/// its height above and a tenth below, inside the image. The photo tests and the quality
/// benchmark make their second avatar from the astronaut with it.
cv::Rect tight_face_crop(const avatar::Landmarks& points, cv::Size size);

/// \brief Per frame, the NCC of the driver's face region (its detector box plus
/// kPrivacyMargin) against the output at the same place (the output resized to the
/// driver's size); frames where the driver shows no face are skipped.
std::vector<double> privacy_ncc(const std::vector<Features>& driver,
                                const std::vector<cv::Mat>& driver_frames,
                                const std::vector<cv::Mat>& output);
inline constexpr double kPrivacyMargin = 0.15;

}  // namespace guise::eval
