#pragma once

#include <memory>
#include <cstdint>
#include <opencv2/core.hpp>
#include <span>
#include <string>
#include <vector>

#include "core/result.hpp"
#include "render/mesh.hpp"

namespace guise::render {

/// \brief Piecewise-affine warp of the framed avatar texture with OpenGL ES 3 on an EGL
/// display without a window: the vendor driver's EGL device where there is a GPU, Mesa's
/// surfaceless platform otherwise (llvmpipe). Renders into an FBO; the readback goes into
/// a pixel-pack buffer so the CPU can work between submit() and fetch().
///
/// The GL context is made current on the calling thread by each call; use one thread at a
/// time. Allocation-free per frame after set_mesh().
class GlesWarper {
 public:
  ~GlesWarper();
  GlesWarper(const GlesWarper&) = delete;
  GlesWarper& operator=(const GlesWarper&) = delete;

  /// \brief Opens an EGL display and a GLES 3 context for \p frame. With
  /// \p require_hardware, refuses software rasterisers (llvmpipe, softpipe).
  static Result<std::unique_ptr<GlesWarper>> create(cv::Size frame, bool require_hardware);

  /// \brief GL_RENDERER, e.g. "llvmpipe (LLVM 15.0.6, 256 bits)".
  const std::string& renderer() const { return renderer_; }
  /// \brief True for llvmpipe/softpipe/swrast.
  bool software() const { return software_; }

  /// \brief Uploads the mesh and the framed texture (BGR, frame size). Allocates.
  Result<void> set_mesh(const Mesh& mesh, const cv::Mat& texture);
  /// \brief Draws the mesh with vertex i at \p targets[i] and starts the readback.
  Result<void> submit(const std::vector<cv::Point2f>& targets);
  /// \brief Waits for the last submit()'s pixels and writes them to \p out (BGR, frame size).
  Result<void> fetch(cv::Mat& out);
  /// \brief submit() then fetch().
  Result<void> warp(const std::vector<cv::Point2f>& targets, cv::Mat& out);

  /// \brief Replaces the part \p box of the uploaded texture with \p texture(box) (BGR,
  /// frame size): the texture basis' change, or the plain texture to undo it.
  Result<void> update_texture(const cv::Mat& texture, cv::Rect box);

  /// \brief With \p on, each submit() also runs a second pass that packs the frame as
  /// YUYV (BT.601 limited range, chroma of each 2x2 block's top-left pixel, as
  /// bgr_to_yuyv()) into an RGBA8 target of width W/2 and reads it back through its own
  /// pixel-pack buffer. Needs an even width.
  Result<void> set_yuyv_pass(bool on);
  bool yuyv_pass() const { return yuyv_on_; }
  /// \brief With \p off, submit() reads back only the YUYV (fetch() then fails).
  void set_bgr_readback(bool on) { bgr_readback_ = on; }
  /// \brief The last submit()'s YUYV into \p out (width x height x 2 bytes).
  Result<void> fetch_yuyv(std::span<std::uint8_t> out);

 private:
  GlesWarper() = default;
  Result<void> make_current();

  cv::Size frame_;
  std::string renderer_;
  bool software_ = true;
  void* display_ = nullptr;  // EGLDisplay
  void* context_ = nullptr;  // EGLContext
  unsigned program_ = 0, texture_ = 0, fbo_ = 0, colour_ = 0, vbo_pos_ = 0, vbo_uv_ = 0, ibo_ = 0,
           pbo_ = 0, vao_ = 0;
  // The YUYV pass: colour_ is a texture it samples; its own program, target and buffer.
  unsigned yuyv_program_ = 0, yuyv_fbo_ = 0, yuyv_colour_ = 0, yuyv_pbo_ = 0, yuyv_vao_ = 0;
  int u_size_ = -1;
  bool yuyv_on_ = false, bgr_readback_ = true, pending_yuyv_ = false;
  bool read_rgb_ = false;  // the implementation reads GL_RGB directly (else RGBA + convert)
  int index_count_ = 0;
  bool pending_ = false;
  std::vector<float> positions_;
};

}  // namespace guise::render
