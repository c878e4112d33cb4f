#pragma once

#include <Eigen/Core>
#include <array>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "avatar/avatar.hpp"
#include "core/frame.hpp"
#include "core/render_modes.hpp"
#include "core/result.hpp"
#include "render/background.hpp"
#include "render/cpu_warper.hpp"
#include "render/framing.hpp"
#include "render/gaze.hpp"
#include "render/mesh.hpp"
#include "render/oral_cavity.hpp"
#include "render/texture_basis.hpp"

namespace guise::render {

class GlesWarper;

/// \brief Which warp implementation renders (config `render.backend`).
using Backend = guise::RenderBackend;  // core/render_modes.hpp: the enum and its names
using guise::parse_backend;

/// \brief Where AvatarRenderer::convert_yuyv() converts BGR to YUYV with the GLES backend.
enum class YuyvConversion {
  kAuto,    ///< the shader pass on a GPU, the CPU on llvmpipe (docs/rendering.md says why)
  kShader,  ///< a second GLES pass packs YUYV (any GLES display); the CPU with the CPU backend
  kCpu,     ///< always the CPU
};

/// \brief What one rendered frame shows: the avatar's shape and eyes.
struct RenderInput {
  const avatar::Avatar* avatar = nullptr;  ///< the avatar prepared with set_avatar()
  /// The avatar's 68 points in OUTPUT frame coordinates (framed: neutral_target() is the
  /// neutral avatar).
  avatar::Landmarks target;
  /// The user's pupil position in each eye's corner frame (pupil_relative(), eq. 19);
  /// [0] is the eye of points 36-41.
  std::array<cv::Point2f, 2> pupil_rel{};
  /// Eyelid opening relative to the user's neutral: 1 open as usual, 0 closed.
  std::array<float, 2> eye_openness{1.f, 1.f};
  /// Mouth opening, 0 closed .. 1 wide open; shades the synthetic interior.
  float mouth_openness = 0;
};

/// \brief The camera side of §VI-C, for mouth = user. Only composite_oral_cavity() reads
/// its pixels, and only when \p confidence passes its threshold.
struct OralCavityInput {
  const CameraFrame* camera = nullptr;
  avatar::Landmarks user_points;  ///< the user's 68 points, camera coordinates
  float confidence = 0;           ///< the tracker's confidence for this frame, 0..1
};

/// \brief Settings of the renderer.
struct RenderOptions {
  cv::Size output{1280, 720};
  Framing framing = Framing::kPortrait;
  cv::Scalar background{0, 0, 0};  ///< letterbox bars and the colour under avatar alpha
  /// What shows behind the head (config render.background); kKeep: the avatar's own
  /// choice (avatar.json "background").
  Background background_override;
  Backend backend = Backend::kAuto;
  MouthMode mouth = MouthMode::kUser;
  OralCavityOptions oral;
  GazeOptions gaze;
  /// Synthetic interior for avatars whose own mouth interior is too small to sample: their
  /// lips' colour at this colour's brightness; this colour itself (BGR) when the lips
  /// cannot be sampled either.
  cv::Scalar mouth_colour{40, 30, 75};
  /// Avatar images larger than this (either side) are refused; smaller than 16 px too.
  int max_image_side = 16384;
  /// The expression texture basis (§VI-A); null renders without it.
  std::shared_ptr<const TextureBasis> texture;
  /// Strength of the texture basis, 0..1 (config render.texture_weight); 0 switches it off.
  float texture_weight = 1.f;
  YuyvConversion yuyv = YuyvConversion::kAuto;
  /// \brief What is wrong with these options (the first problem found), or nothing.
  Result<void> validate() const;
};

/// \brief The avatar renderer (§VI): the framed avatar image, piecewise-affine warped to
/// the target shape over a Delaunay mesh (CPU or GLES), then the eyes (gaze transfer)
/// and the mouth interior (synthetic, or the user's oral cavity) composited on the CPU.
///
/// set_avatar() allocates (once per avatar switch); render() does not. Not thread-safe:
/// one thread calls it (the GLES context is made current on that thread per call).
class AvatarRenderer {
 public:
  static Result<std::unique_ptr<AvatarRenderer>> create(const RenderOptions& options);
  ~AvatarRenderer();

  /// \brief Prepares \p avatar: checks and converts its image (grey, BGRA, 16 bit), frames
  /// it, extracts the irises, builds the mesh, uploads. On error the previous avatar stays.
  Result<void> set_avatar(const avatar::Avatar& avatar);
  /// \brief Renders \p input into \p out (output size, BGR). \p oral (may be null) is used
  /// only with mouth = user. On error \p out is left as the neutral avatar.
  Result<void> render(const RenderInput& input, const OralCavityInput* oral, RenderedFrame& out);

  /// \brief Changes what shows behind the head (`guisectl set background`); the avatar is
  /// prepared again at the next render() (a few ms, like a switch).
  void set_background(const Background& background);

  /// \brief An input that reproduces the neutral avatar; its avatar pointer is the one
  /// given to the last set_avatar(), which the caller keeps alive.
  RenderInput neutral_input() const;
  /// \brief The avatar's 68 points framed into the output.
  const avatar::Landmarks& neutral_target() const { return framed_points_; }
  /// \brief Whether the avatar is a photo (not a drawing on a flat ground, is_drawing()).
  bool photo() const { return photo_; }
  /// \brief \p avatar_points (avatar image pixels, e.g. the transfer's shape) mapped into
  /// the output frame with framing(): what RenderInput::target wants.
  avatar::Landmarks to_output(const avatar::Landmarks& avatar_points) const;
  /// \brief The 2x3 (CV_64F) map from avatar image pixels to output pixels.
  const cv::Mat& framing() const { return framing_; }
  /// \brief The framed avatar as set (before the irises are removed).
  const cv::Mat& framed_avatar() const { return framed_; }
  const Mesh& mesh() const { return mesh_; }
  /// \brief The backend in use and, for GLES, the GL renderer string.
  Backend backend() const { return gles_ ? Backend::kGles : Backend::kCpu; }
  std::string backend_description() const;
  /// \brief Whether the last render() composited the user's oral cavity.
  bool last_used_user_mouth() const { return last_user_mouth_; }

  /// \brief Sets the texture basis' strength live (0..1; 0 is bit-identical to no basis).
  Result<void> set_texture_weight(float weight);
  float texture_weight() const { return options_.texture_weight; }
  /// \brief The texture basis as prepared for the current avatar.
  const TextureSynth& texture_synth() const { return texture_synth_; }
  /// \brief Whether the last render() added the texture basis' change.
  bool last_used_texture() const { return last_textured_; }

  /// \brief Converts \p frame to YUYV into \p out (frame_bytes(kYuyv, w, h) bytes), the
  /// same bytes as bgr_to_yuyv(). For the frame the last render() wrote on the CPU backend
  /// only its changed rows and columns are converted; the rest comes from the neutral
  /// frame's YUYV, cached at set_avatar(). With the GLES shader pass (switched on by the
  /// first call, used from the next frame) the GPU's YUYV is used and the face (eyes and
  /// mouth, composited on the CPU) converted over it. Any other frame is converted whole.
  /// Allocation-free after the first call.
  void convert_yuyv(const RenderedFrame& frame, std::span<std::uint8_t> out);
  /// \brief convert_yuyv() of \p frame into \p bytes (a buffer of frame-height x
  /// frame-width CV_8UC2), attached to the frame as RenderedFrame::yuyv() for the sinks.
  /// Call it right after render() wrote the frame. A buffer of another size or type is
  /// not attached (the sinks then convert the frame themselves).
  void attach_yuyv(RenderedFrame& frame, BufferPool::Ref bytes);
  /// \brief Whether convert_yuyv() takes the GLES shader pass's YUYV (chosen at create()).
  bool yuyv_in_shader() const { return yuyv_shader_; }
  /// \brief Whether the last convert_yuyv() took the shader pass's bytes.
  bool last_yuyv_from_shader() const { return last_yuyv_shader_; }
  /// \brief The part of the last rendered frame that may differ from the neutral texture
  /// (empty after an error).
  cv::Rect last_changed() const { return changed_; }

 private:
  explicit AvatarRenderer(const RenderOptions& options);
  Result<void> check_input(const RenderInput& input) const;

  RenderOptions options_;
  std::unique_ptr<GlesWarper> gles_;
  CpuWarper cpu_;
  GazeSynth gaze_;
  MouthScratch mouth_scratch_;
  OralCavityOptions oral_;  // options_.oral as fitted to the current avatar
  Mesh mesh_;
  cv::Mat framing_;
  cv::Mat framed_;   // the framed avatar image (the neutral frame)
  cv::Mat texture_;  // framed_ with the irises removed: what the warp samples
  avatar::Landmarks framed_points_;
  bool photo_ = false;
  cv::Scalar interior_colour_;
  bool own_teeth_ = false;  // the avatar's picture shows its teeth: paint_own_teeth()
  std::vector<cv::Point2f> targets_;
  TextureSynth texture_synth_;
  cv::Mat textured_;           // texture_ plus the texture basis' change (inside its box)
  bool last_textured_ = false;
  bool gles_textured_ = false;  // the GLES texture holds textured_'s box, not texture_'s
  // convert_yuyv(): the YUYV of texture_, and what the last render() wrote where.
  std::vector<std::uint8_t> yuyv_static_;
  cv::Mat yuyv_scratch_;
  cv::Rect changed_;
  cv::Rect face_box_;  // the target landmarks' box, with the compositing margin
  const uchar* last_out_ = nullptr;
  bool yuyv_shader_ = false;
  bool last_yuyv_shader_ = false;
  bool gles_yuyv_ready_ = false;  // the last GLES warp also packed YUYV
  // Which avatar was prepared: the pipeline may reassign its Avatar in place, so the
  // address alone does not identify it.
  const avatar::Avatar* prepared_ = nullptr;
  const uchar* prepared_pixels_ = nullptr;
  std::string prepared_name_;
  bool last_user_mouth_ = false;
  bool reprepare_ = false;  // set_background() was called: set_avatar() again
};

/// \brief Converts an avatar image to 8-bit BGR: grey is expanded, alpha composited over
/// \p background, 16-bit scaled. Refuses empty images, other depths and channel counts.
Result<cv::Mat> to_bgr8(const cv::Mat& image, const cv::Scalar& background, std::string_view what);

}  // namespace guise::render
