#include "render/gles_warper.hpp"

#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <GLES3/gl3.h>
#include <fmt/format.h>

#include <cstring>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <string_view>

namespace guise::render {

namespace {

constexpr const char* kVertexShader = R"(#version 300 es
in vec2 a_pos;
in vec2 a_uv;
uniform vec2 u_size;
out vec2 v_uv;
void main() {
  v_uv = a_uv;
  // OpenCV pixel centres are at integers, GL's at +0.5; rows are not flipped, so the
  // readback's first row is the image's first row.
  gl_Position = vec4((a_pos + 0.5) / u_size * 2.0 - 1.0, 0.0, 1.0);
}
)";

constexpr const char* kFragmentShader = R"(#version 300 es
precision highp float;
in vec2 v_uv;
uniform sampler2D u_tex;
out vec4 o_colour;
void main() { o_colour = vec4(texture(u_tex, v_uv).rgb, 1.0); }
)";

// The YUYV pass: one big triangle over the W/2 x H target.
constexpr const char* kQuadVertexShader = R"(#version 300 es
void main() {
  vec2 p = vec2(float((gl_VertexID & 1) << 2) - 1.0, float((gl_VertexID & 2) << 1) - 1.0);
  gl_Position = vec4(p, 0.0, 1.0);
}
)";

// Texel (x, y) of the target holds pixels 2x and 2x+1 of row y as Y0 U Y1 V. The warp's
// texture holds BGR bytes as "RGB", so .r is blue. Integer pixel values and OpenCV's
// fixed-point BT.601 coefficients (x / 2^20, rounded at +0.5), so the bytes match
// bgr_to_yuyv(): chroma from the top-left pixel of each 2x2 block, as OpenCV's I420.
constexpr const char* kYuyvFragmentShader = R"(#version 300 es
precision highp float;
precision highp int;
uniform highp sampler2D u_frame;
out vec4 o_colour;
const vec3 kY = vec3(102760.0, 528482.0, 269484.0) / 1048576.0;
const vec3 kU = vec3(460324.0, -305135.0, -155188.0) / 1048576.0;
const vec3 kV = vec3(-74448.0, -385875.0, 460324.0) / 1048576.0;
vec3 bgr(ivec2 p) { return floor(texelFetch(u_frame, p, 0).rgb * 255.0 + 0.5); }
void main() {
  ivec2 q = ivec2(gl_FragCoord.xy);
  ivec2 a = ivec2(2 * q.x, q.y);
  vec3 p0 = bgr(a);
  vec3 p1 = bgr(a + ivec2(1, 0));
  vec3 pc = bgr(ivec2(a.x, q.y - q.y % 2));
  vec4 yuyv = floor(vec4(dot(p0, kY) + 16.0, dot(pc, kU) + 128.0, dot(p1, kY) + 16.0,
                         dot(pc, kV) + 128.0) + 0.5);
  o_colour = clamp(yuyv, 0.0, 255.0) / 255.0;
}
)";

Result<GLuint> link(GLuint vs, GLuint fs) {
  const GLuint p = glCreateProgram();
  glAttachShader(p, vs);
  glAttachShader(p, fs);
  glBindAttribLocation(p, 0, "a_pos");
  glBindAttribLocation(p, 1, "a_uv");
  glLinkProgram(p);
  glDeleteShader(vs);
  glDeleteShader(fs);
  GLint linked = 0;
  glGetProgramiv(p, GL_LINK_STATUS, &linked);
  if (!linked) {
    char log[1024] = {};
    glGetProgramInfoLog(p, sizeof log, nullptr, log);
    glDeleteProgram(p);
    return make_error(Errc::kInternal, fmt::format("GLES program link failed: {}", log));
  }
  return p;
}

bool has_extension(const char* list, std::string_view name) {
  if (list == nullptr) return false;
  std::string_view all(list);
  std::size_t pos = 0;
  while ((pos = all.find(name, pos)) != std::string_view::npos) {
    const bool start = pos == 0 || all[pos - 1] == ' ';
    const bool end = pos + name.size() == all.size() || all[pos + name.size()] == ' ';
    if (start && end) return true;
    pos += name.size();
  }
  return false;
}

bool is_software(std::string_view renderer) {
  return renderer.find("llvmpipe") != std::string_view::npos ||
         renderer.find("softpipe") != std::string_view::npos ||
         renderer.find("swrast") != std::string_view::npos ||
         renderer.find("SwiftShader") != std::string_view::npos;
}

struct Opened {
  EGLDisplay display = EGL_NO_DISPLAY;
  EGLContext context = EGL_NO_CONTEXT;
  std::string renderer;
};

// Initialises \p display and makes a GLES 3 context current without a surface.
Result<Opened> open_context(EGLDisplay display) {
  if (display == EGL_NO_DISPLAY) return make_error(Errc::kUnsupported, "no EGL display");
  EGLint major = 0, minor = 0;
  if (!eglInitialize(display, &major, &minor)) {
    return make_error(Errc::kUnsupported,
                      fmt::format("eglInitialize failed (0x{:x})", eglGetError()));
  }
  if (!has_extension(eglQueryString(display, EGL_EXTENSIONS), "EGL_KHR_surfaceless_context")) {
    return make_error(Errc::kUnsupported, "the EGL display lacks EGL_KHR_surfaceless_context");
  }
  eglBindAPI(EGL_OPENGL_ES_API);
  const EGLint config_attribs[] = {EGL_RENDERABLE_TYPE, EGL_OPENGL_ES3_BIT, EGL_SURFACE_TYPE,
                                   EGL_PBUFFER_BIT, EGL_NONE};
  EGLConfig config = nullptr;
  EGLint n = 0;
  if (!eglChooseConfig(display, config_attribs, &config, 1, &n) || n < 1) {
    config = nullptr;  // EGL_KHR_no_config_context: a context needs no config without surfaces
    if (!has_extension(eglQueryString(display, EGL_EXTENSIONS), "EGL_KHR_no_config_context")) {
      return make_error(Errc::kUnsupported, "the EGL display has no OpenGL ES 3 config");
    }
  }
  const EGLint context_attribs[] = {EGL_CONTEXT_MAJOR_VERSION, 3, EGL_CONTEXT_MINOR_VERSION, 0,
                                    EGL_NONE};
  EGLContext context = eglCreateContext(display, config, EGL_NO_CONTEXT, context_attribs);
  if (context == EGL_NO_CONTEXT) {
    return make_error(Errc::kUnsupported,
                      fmt::format("eglCreateContext (GLES 3.0) failed (0x{:x})", eglGetError()));
  }
  if (!eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, context)) {
    eglDestroyContext(display, context);
    return make_error(Errc::kUnsupported,
                      fmt::format("eglMakeCurrent failed (0x{:x})", eglGetError()));
  }
  const auto* r = reinterpret_cast<const char*>(glGetString(GL_RENDERER));
  return Opened{display, context, r ? r : "unknown"};
}

void close_context(const Opened& o) {
  eglMakeCurrent(o.display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
  eglDestroyContext(o.display, o.context);
}

Result<GLuint> compile(GLenum type, const char* source) {
  const GLuint s = glCreateShader(type);
  glShaderSource(s, 1, &source, nullptr);
  glCompileShader(s);
  GLint ok = 0;
  glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    char log[1024] = {};
    glGetShaderInfoLog(s, sizeof log, nullptr, log);
    glDeleteShader(s);
    return make_error(Errc::kInternal, fmt::format("GLES shader compilation failed: {}", log));
  }
  return s;
}

}  // namespace

GlesWarper::~GlesWarper() {
  if (context_ == nullptr) return;
  if (make_current()) {
    const GLuint buffers[] = {vbo_pos_, vbo_uv_, ibo_, pbo_, yuyv_pbo_};
    glDeleteBuffers(5, buffers);
    const GLuint textures[] = {texture_, colour_, yuyv_colour_};
    glDeleteTextures(3, textures);
    const GLuint fbos[] = {fbo_, yuyv_fbo_};
    glDeleteFramebuffers(2, fbos);
    const GLuint vaos[] = {vao_, yuyv_vao_};
    glDeleteVertexArrays(2, vaos);
    glDeleteProgram(program_);
    glDeleteProgram(yuyv_program_);
  }
  // No eglTerminate: the display is shared by every context of the process (EGL returns
  // the same handle), and terminating it would pull it from under another renderer.
  close_context({display_, context_, {}});
}

Result<std::unique_ptr<GlesWarper>> GlesWarper::create(cv::Size frame, bool require_hardware) {
  const char* client = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
  auto get_platform_display = reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(
      eglGetProcAddress("eglGetPlatformDisplayEXT"));
  if (get_platform_display == nullptr || !has_extension(client, "EGL_EXT_platform_base")) {
    return make_error(Errc::kUnsupported,
                      "EGL lacks EGL_EXT_platform_base; install libegl1 and "
                      "libegl-mesa0 (or the GPU vendor's EGL), or set "
                      "render.backend = cpu");
  }
  std::string tried;
  std::optional<Opened> chosen;
  // A GPU first: the vendor's EGL exposes it as an EGL device.
  auto query_devices =
      reinterpret_cast<PFNEGLQUERYDEVICESEXTPROC>(eglGetProcAddress("eglQueryDevicesEXT"));
  if (query_devices != nullptr && has_extension(client, "EGL_EXT_platform_device")) {
    EGLDeviceEXT devices[8];
    EGLint count = 0;
    if (query_devices(8, devices, &count)) {
      for (EGLint i = 0; i < count && !chosen; ++i) {
        auto o = open_context(get_platform_display(EGL_PLATFORM_DEVICE_EXT, devices[i], nullptr));
        if (!o) {
          tried += fmt::format(" device {}: {};", i, o.error().message);
          continue;
        }
        if (is_software(o->renderer)) {
          tried += fmt::format(" device {}: {} (software);", i, o->renderer);
          close_context(*o);
          continue;
        }
        chosen = *o;
      }
    }
  }
  if (!chosen && !require_hardware && has_extension(client, "EGL_MESA_platform_surfaceless")) {
    auto o = open_context(
        get_platform_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr));
    if (o) {
      chosen = *o;
    } else {
      tried += fmt::format(" surfaceless: {};", o.error().message);
    }
  }
  if (!chosen) {
    return make_error(
        Errc::kUnsupported,
        fmt::format("no usable {}EGL/GLES 3 display (tried:{}); set render.backend = "
                    "cpu, or install libegl-mesa0 and libgl1-mesa-dri",
                    require_hardware ? "hardware " : "", tried.empty() ? " nothing" : tried));
  }
  std::unique_ptr<GlesWarper> w(new GlesWarper());
  w->frame_ = frame;
  w->display_ = chosen->display;
  w->context_ = chosen->context;
  w->renderer_ = chosen->renderer;
  w->software_ = is_software(w->renderer_);

  GLint max_size = 0;
  glGetIntegerv(GL_MAX_RENDERBUFFER_SIZE, &max_size);
  if (frame.width > max_size || frame.height > max_size) {
    return make_error(Errc::kUnsupported,
                      fmt::format("{} renders at most {}x{}; the output is {}x{}", w->renderer_,
                                  max_size, max_size, frame.width, frame.height));
  }
  auto vs = compile(GL_VERTEX_SHADER, kVertexShader);
  if (!vs) return vs.error();
  auto fs = compile(GL_FRAGMENT_SHADER, kFragmentShader);
  if (!fs) return fs.error();
  auto program = link(*vs, *fs);
  if (!program) return program.error();
  w->program_ = *program;
  w->u_size_ = glGetUniformLocation(w->program_, "u_size");

  // The colour target is a texture so the YUYV pass can read it.
  glGenFramebuffers(1, &w->fbo_);
  glGenTextures(1, &w->colour_);
  glBindTexture(GL_TEXTURE_2D, w->colour_);
  glTexStorage2D(GL_TEXTURE_2D, 1, GL_RGBA8, frame.width, frame.height);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
  glBindFramebuffer(GL_FRAMEBUFFER, w->fbo_);
  glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, w->colour_, 0);
  if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE) {
    return make_error(Errc::kUnsupported, "GLES framebuffer (RGBA8) is incomplete");
  }
  GLint read_format = 0, read_type = 0;
  glGetIntegerv(GL_IMPLEMENTATION_COLOR_READ_FORMAT, &read_format);
  glGetIntegerv(GL_IMPLEMENTATION_COLOR_READ_TYPE, &read_type);
  w->read_rgb_ = read_format == GL_RGB && read_type == GL_UNSIGNED_BYTE;
  glGenBuffers(1, &w->pbo_);
  glBindBuffer(GL_PIXEL_PACK_BUFFER, w->pbo_);
  glBufferData(GL_PIXEL_PACK_BUFFER, static_cast<GLsizeiptr>(frame.area()) * (w->read_rgb_ ? 3 : 4),
               nullptr, GL_STREAM_READ);
  glBindBuffer(GL_PIXEL_PACK_BUFFER, 0);
  glGenTextures(1, &w->texture_);
  glGenVertexArrays(1, &w->vao_);
  glGenBuffers(1, &w->vbo_pos_);
  glGenBuffers(1, &w->vbo_uv_);
  glGenBuffers(1, &w->ibo_);
  if (glGetError() != GL_NO_ERROR) return make_error(Errc::kInternal, "GLES set-up failed");
  return w;
}

Result<void> GlesWarper::make_current() {
  if (eglGetCurrentContext() == context_) return {};
  if (!eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, context_)) {
    return make_error(Errc::kInternal,
                      fmt::format("eglMakeCurrent failed (0x{:x})", eglGetError()));
  }
  return {};
}

Result<void> GlesWarper::set_mesh(const Mesh& mesh, const cv::Mat& texture) {
  if (auto r = make_current(); !r) return r;
  if (texture.size() != frame_ || texture.type() != CV_8UC3 || mesh.frame != frame_) {
    return make_error(Errc::kInternal,
                      "GLES warper: texture or mesh does not match the frame size");
  }
  cv::Mat tex = texture.isContinuous() ? texture : texture.clone();
  glBindTexture(GL_TEXTURE_2D, texture_);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  // BGR bytes go in as "RGB": the shader copies channels, so the readback is BGR(A) again.
  glTexImage2D(GL_TEXTURE_2D, 0, GL_RGB8, tex.cols, tex.rows, 0, GL_RGB, GL_UNSIGNED_BYTE,
               tex.data);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);

  std::vector<float> uv;
  for (const auto& v : mesh.vertices) {
    uv.push_back((v.x + 0.5f) / static_cast<float>(frame_.width));
    uv.push_back((v.y + 0.5f) / static_cast<float>(frame_.height));
  }
  std::vector<GLuint> indices;
  for (const auto& t : mesh.triangles)
    indices.insert(indices.end(), {GLuint(t[0]), GLuint(t[1]), GLuint(t[2])});
  index_count_ = static_cast<int>(indices.size());
  positions_.assign(mesh.vertices.size() * 2, 0.f);

  glBindVertexArray(vao_);
  glBindBuffer(GL_ARRAY_BUFFER, vbo_pos_);
  glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(positions_.size() * sizeof(float)), nullptr,
               GL_DYNAMIC_DRAW);
  glVertexAttribPointer(0, 2, GL_FLOAT, GL_FALSE, 0, nullptr);
  glEnableVertexAttribArray(0);
  glBindBuffer(GL_ARRAY_BUFFER, vbo_uv_);
  glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(uv.size() * sizeof(float)), uv.data(),
               GL_STATIC_DRAW);
  glVertexAttribPointer(1, 2, GL_FLOAT, GL_FALSE, 0, nullptr);
  glEnableVertexAttribArray(1);
  glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, ibo_);
  glBufferData(GL_ELEMENT_ARRAY_BUFFER, static_cast<GLsizeiptr>(indices.size() * sizeof(GLuint)),
               indices.data(), GL_STATIC_DRAW);
  glBindVertexArray(0);
  pending_ = false;
  if (const GLenum e = glGetError(); e != GL_NO_ERROR) {
    return make_error(Errc::kInternal, fmt::format("GLES mesh upload failed (0x{:x})", e));
  }
  return {};
}

Result<void> GlesWarper::submit(const std::vector<cv::Point2f>& targets) {
  if (auto r = make_current(); !r) return r;
  if (targets.size() * 2 != positions_.size()) {
    return make_error(Errc::kInternal, "GLES warper: target count does not match the mesh");
  }
  for (std::size_t i = 0; i < targets.size(); ++i) {
    positions_[2 * i] = targets[i].x;
    positions_[2 * i + 1] = targets[i].y;
  }
  glBindFramebuffer(GL_FRAMEBUFFER, fbo_);
  glViewport(0, 0, frame_.width, frame_.height);
  glDisable(GL_BLEND);
  glDisable(GL_DEPTH_TEST);
  glDisable(GL_CULL_FACE);
  glClearColor(0, 0, 0, 1);
  glClear(GL_COLOR_BUFFER_BIT);
  glUseProgram(program_);
  glUniform2f(u_size_, static_cast<float>(frame_.width), static_cast<float>(frame_.height));
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_2D, texture_);
  glBindVertexArray(vao_);
  glBindBuffer(GL_ARRAY_BUFFER, vbo_pos_);
  glBufferSubData(GL_ARRAY_BUFFER, 0, static_cast<GLsizeiptr>(positions_.size() * sizeof(float)),
                  positions_.data());
  glDrawElements(GL_TRIANGLES, index_count_, GL_UNSIGNED_INT, nullptr);
  glBindVertexArray(0);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  if (bgr_readback_) {
    glBindBuffer(GL_PIXEL_PACK_BUFFER, pbo_);
    glReadPixels(0, 0, frame_.width, frame_.height, read_rgb_ ? GL_RGB : GL_RGBA,
                 GL_UNSIGNED_BYTE, nullptr);
  }
  if (yuyv_on_) {
    glBindFramebuffer(GL_FRAMEBUFFER, yuyv_fbo_);
    glViewport(0, 0, frame_.width / 2, frame_.height);
    glUseProgram(yuyv_program_);
    glBindTexture(GL_TEXTURE_2D, colour_);
    glBindVertexArray(yuyv_vao_);
    glDrawArrays(GL_TRIANGLES, 0, 3);
    glBindVertexArray(0);
    glBindBuffer(GL_PIXEL_PACK_BUFFER, yuyv_pbo_);
    glReadPixels(0, 0, frame_.width / 2, frame_.height, GL_RGBA, GL_UNSIGNED_BYTE, nullptr);
  }
  glBindBuffer(GL_PIXEL_PACK_BUFFER, 0);
  glFlush();
  pending_ = bgr_readback_;
  pending_yuyv_ = yuyv_on_;
  if (const GLenum e = glGetError(); e != GL_NO_ERROR) {
    return make_error(Errc::kInternal, fmt::format("GLES draw failed (0x{:x})", e));
  }
  return {};
}

Result<void> GlesWarper::fetch(cv::Mat& out) {
  if (!pending_) return make_error(Errc::kInternal, "GLES warper: fetch() without submit()");
  if (auto r = make_current(); !r) return r;
  pending_ = false;
  const std::size_t bytes = static_cast<std::size_t>(frame_.area()) * (read_rgb_ ? 3 : 4);
  glBindBuffer(GL_PIXEL_PACK_BUFFER, pbo_);
  const void* p =
      glMapBufferRange(GL_PIXEL_PACK_BUFFER, 0, static_cast<GLsizeiptr>(bytes), GL_MAP_READ_BIT);
  if (p == nullptr) {
    glBindBuffer(GL_PIXEL_PACK_BUFFER, 0);
    return make_error(Errc::kInternal,
                      fmt::format("GLES readback map failed (0x{:x})", glGetError()));
  }
  const cv::Mat src(frame_, read_rgb_ ? CV_8UC3 : CV_8UC4, const_cast<void*>(p));
  if (read_rgb_) {
    src.copyTo(out);
  } else {
    cv::cvtColor(src, out, cv::COLOR_BGRA2BGR);
  }
  glUnmapBuffer(GL_PIXEL_PACK_BUFFER);
  glBindBuffer(GL_PIXEL_PACK_BUFFER, 0);
  return {};
}

Result<void> GlesWarper::warp(const std::vector<cv::Point2f>& targets, cv::Mat& out) {
  if (auto r = submit(targets); !r) return r;
  return fetch(out);
}

Result<void> GlesWarper::update_texture(const cv::Mat& texture, cv::Rect box) {
  if (auto r = make_current(); !r) return r;
  box &= cv::Rect(cv::Point(0, 0), frame_);
  if (texture.size() != frame_ || texture.type() != CV_8UC3 || texture.step % 3 != 0) {
    return make_error(Errc::kInternal, "GLES warper: texture update does not match the frame");
  }
  if (box.empty()) return {};
  glBindTexture(GL_TEXTURE_2D, texture_);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  glPixelStorei(GL_UNPACK_ROW_LENGTH, static_cast<GLint>(texture.step / 3));
  glTexSubImage2D(GL_TEXTURE_2D, 0, box.x, box.y, box.width, box.height, GL_RGB, GL_UNSIGNED_BYTE,
                  texture.ptr<cv::Vec3b>(box.y) + box.x);
  glPixelStorei(GL_UNPACK_ROW_LENGTH, 0);
  if (const GLenum e = glGetError(); e != GL_NO_ERROR) {
    return make_error(Errc::kInternal, fmt::format("GLES texture update failed (0x{:x})", e));
  }
  return {};
}

Result<void> GlesWarper::set_yuyv_pass(bool on) {
  if (!on) {
    yuyv_on_ = pending_yuyv_ = false;
    return {};
  }
  if (frame_.width % 2 != 0) {
    return make_error(Errc::kUnsupported,
                      fmt::format("the YUYV pass needs an even width, not {}", frame_.width));
  }
  if (auto r = make_current(); !r) return r;
  if (yuyv_program_ == 0) {
    auto vs = compile(GL_VERTEX_SHADER, kQuadVertexShader);
    if (!vs) return vs.error();
    auto fs = compile(GL_FRAGMENT_SHADER, kYuyvFragmentShader);
    if (!fs) return fs.error();
    auto program = link(*vs, *fs);
    if (!program) return program.error();
    yuyv_program_ = *program;
    glUseProgram(yuyv_program_);
    glUniform1i(glGetUniformLocation(yuyv_program_, "u_frame"), 0);
    glGenTextures(1, &yuyv_colour_);
    glBindTexture(GL_TEXTURE_2D, yuyv_colour_);
    glTexStorage2D(GL_TEXTURE_2D, 1, GL_RGBA8, frame_.width / 2, frame_.height);
    glGenFramebuffers(1, &yuyv_fbo_);
    glBindFramebuffer(GL_FRAMEBUFFER, yuyv_fbo_);
    glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, yuyv_colour_, 0);
    const GLenum status = glCheckFramebufferStatus(GL_FRAMEBUFFER);
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
    if (status != GL_FRAMEBUFFER_COMPLETE) {
      return make_error(Errc::kUnsupported, "GLES YUYV framebuffer (RGBA8, W/2) is incomplete");
    }
    glGenBuffers(1, &yuyv_pbo_);
    glBindBuffer(GL_PIXEL_PACK_BUFFER, yuyv_pbo_);
    glBufferData(GL_PIXEL_PACK_BUFFER, static_cast<GLsizeiptr>(frame_.area()) * 2, nullptr,
                 GL_STREAM_READ);
    glBindBuffer(GL_PIXEL_PACK_BUFFER, 0);
    glGenVertexArrays(1, &yuyv_vao_);
    if (const GLenum e = glGetError(); e != GL_NO_ERROR) {
      return make_error(Errc::kInternal, fmt::format("GLES YUYV pass set-up failed (0x{:x})", e));
    }
  }
  yuyv_on_ = true;
  return {};
}

Result<void> GlesWarper::fetch_yuyv(std::span<std::uint8_t> out) {
  if (!pending_yuyv_) {
    return make_error(Errc::kInternal, "GLES warper: fetch_yuyv() without a submit() with the YUYV pass");
  }
  const std::size_t bytes = static_cast<std::size_t>(frame_.area()) * 2;
  if (out.size() < bytes) return make_error(Errc::kInternal, "GLES warper: YUYV buffer too small");
  if (auto r = make_current(); !r) return r;
  pending_yuyv_ = false;
  glBindBuffer(GL_PIXEL_PACK_BUFFER, yuyv_pbo_);
  const void* p =
      glMapBufferRange(GL_PIXEL_PACK_BUFFER, 0, static_cast<GLsizeiptr>(bytes), GL_MAP_READ_BIT);
  if (p == nullptr) {
    glBindBuffer(GL_PIXEL_PACK_BUFFER, 0);
    return make_error(Errc::kInternal,
                      fmt::format("GLES YUYV readback map failed (0x{:x})", glGetError()));
  }
  std::memcpy(out.data(), p, bytes);
  glUnmapBuffer(GL_PIXEL_PACK_BUFFER);
  glBindBuffer(GL_PIXEL_PACK_BUFFER, 0);
  return {};
}

}  // namespace guise::render
