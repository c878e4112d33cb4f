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
    const GLuint buffers[] = {vbo_pos_, vbo_uv_, ibo_, pbo_};
    glDeleteBuffers(4, buffers);
    glDeleteTextures(1, &texture_);
    glDeleteRenderbuffers(1, &colour_);
    glDeleteFramebuffers(1, &fbo_);
    glDeleteVertexArrays(1, &vao_);
    glDeleteProgram(program_);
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
  w->program_ = glCreateProgram();
  glAttachShader(w->program_, *vs);
  glAttachShader(w->program_, *fs);
  glBindAttribLocation(w->program_, 0, "a_pos");
  glBindAttribLocation(w->program_, 1, "a_uv");
  glLinkProgram(w->program_);
  glDeleteShader(*vs);
  glDeleteShader(*fs);
  GLint linked = 0;
  glGetProgramiv(w->program_, GL_LINK_STATUS, &linked);
  if (!linked) return make_error(Errc::kInternal, "GLES program link failed");
  w->u_size_ = glGetUniformLocation(w->program_, "u_size");

  glGenFramebuffers(1, &w->fbo_);
  glGenRenderbuffers(1, &w->colour_);
  glBindRenderbuffer(GL_RENDERBUFFER, w->colour_);
  glRenderbufferStorage(GL_RENDERBUFFER, GL_RGBA8, frame.width, frame.height);
  glBindFramebuffer(GL_FRAMEBUFFER, w->fbo_);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, w->colour_);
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
  glBindBuffer(GL_PIXEL_PACK_BUFFER, pbo_);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, frame_.width, frame_.height, read_rgb_ ? GL_RGB : GL_RGBA, GL_UNSIGNED_BYTE,
               nullptr);
  glBindBuffer(GL_PIXEL_PACK_BUFFER, 0);
  glFlush();
  pending_ = true;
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

}  // namespace guise::render
