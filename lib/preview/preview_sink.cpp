#include "preview/preview_sink.hpp"

#include <GLFW/glfw3.h>

#include <algorithm>
#include <cmath>
#include <cstring>

#include <fmt/format.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <spdlog/spdlog.h>

namespace guise::io {
namespace {

// A caption in a darkened band along the bottom, as large as fits (the guided capture's
// prompt on the preview; never on a camera's frames).
void draw_caption(cv::Mat& bgr, const std::string& text) {
  const int band = std::max(20, bgr.rows / 10);
  cv::Mat strip = bgr(cv::Rect(0, bgr.rows - band, bgr.cols, band));
  strip.convertTo(strip, -1, 0.3);
  const int font = cv::FONT_HERSHEY_SIMPLEX;
  double scale = band / 40.0;
  int base = 0;
  cv::Size size = cv::getTextSize(text, font, scale, 1, &base);
  if (size.width > bgr.cols - 8) {
    scale *= static_cast<double>(bgr.cols - 8) / size.width;
    size = cv::getTextSize(text, font, scale, 1, &base);
  }
  const int thickness = std::max(1, static_cast<int>(scale * 2));
  cv::putText(bgr, text, {4, bgr.rows - (band - size.height) / 2}, font, scale,
              cv::Scalar(255, 255, 255), thickness, cv::LINE_AA);
}

constexpr int kMaxWindowWidth = 1280;  // larger outputs are shown scaled down
constexpr int kMaxWindowHeight = 720;
constexpr double kEventWaitS = 0.1;     // also the longest a close takes to notice

std::mutex g_glfw_mutex;  // GLFW is process-global: one preview at a time
bool g_glfw_in_use = false;
thread_local std::string g_glfw_error;

void on_glfw_error(int code, const char* text) {
  g_glfw_error = fmt::format("GLFW error {:#x}: {}", code, text ? text : "?");
}

}  // namespace

PreviewSink::PreviewSink(const OutputFormat& format) : format_(format) {
  pending_.create(format.height, format.width, CV_8UC3);
}

Result<std::unique_ptr<PreviewSink>> PreviewSink::open(const OutputFormat& format) {
  if (format.width <= 0 || format.height <= 0) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("preview size {}x{} must be positive", format.width,
                                  format.height));
  }
  {
    std::lock_guard lock(g_glfw_mutex);
    if (g_glfw_in_use) {
      return make_error(Errc::kBusy, "a preview window is already open; guise shows one at a time");
    }
    g_glfw_in_use = true;
  }
  std::unique_ptr<PreviewSink> sink(new PreviewSink(format));
  sink->thread_ = std::thread([s = sink.get()] { s->run(); });
  std::unique_lock lock(sink->mutex_);
  sink->cv_.wait(lock, [&] { return sink->started_; });
  if (!sink->init_error_.empty()) {
    const std::string msg = sink->init_error_;
    lock.unlock();
    return make_error(Errc::kUnsupported, msg);  // ~PreviewSink joins the finished thread
  }
  return sink;
}

PreviewSink::~PreviewSink() {
  stop_ = true;
  wake();
  if (thread_.joinable()) thread_.join();
  std::lock_guard lock(g_glfw_mutex);
  g_glfw_in_use = false;
}

void PreviewSink::run() {
  glfwSetErrorCallback(on_glfw_error);
  const auto fail = [&](std::string msg) {
    std::lock_guard lock(mutex_);
    init_error_ = std::move(msg);
    started_ = true;
    closed_ = true;
    cv_.notify_all();
  };
  if (!glfwInit()) {
    fail(fmt::format("cannot open the preview window: {} (is DISPLAY set? the preview needs an X "
                     "display; run under X, or use xvfb-run -a, or drop the preview sink)",
                     g_glfw_error.empty() ? "glfwInit failed" : g_glfw_error));
    return;
  }
  const double scale = std::min({1.0, double(kMaxWindowWidth) / format_.width,
                                 double(kMaxWindowHeight) / format_.height});
  const int win_w = std::max(1, static_cast<int>(std::lround(format_.width * scale)));
  const int win_h = std::max(1, static_cast<int>(std::lround(format_.height * scale)));
  glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 2);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 1);
  GLFWwindow* window = glfwCreateWindow(win_w, win_h, "guise preview", nullptr, nullptr);
  if (!window) {
    const std::string err = g_glfw_error;
    glfwTerminate();
    fail(fmt::format("cannot open the preview window ({}x{}): {}", win_w, win_h,
                     err.empty() ? "glfwCreateWindow failed" : err));
    return;
  }
  glfwMakeContextCurrent(window);
  glfwSwapInterval(0);  // the sink is paced by the daemon's output clock, not the display
  {
    std::lock_guard lock(wake_mutex_);
    glfw_live_ = true;
  }

  GLuint texture = 0;
  glGenTextures(1, &texture);
  glBindTexture(GL_TEXTURE_2D, texture);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glTexImage2D(GL_TEXTURE_2D, 0, GL_RGB8, format_.width, format_.height, 0, GL_BGR,
               GL_UNSIGNED_BYTE, nullptr);
  glEnable(GL_TEXTURE_2D);
  cv::Mat shown(format_.height, format_.width, CV_8UC3, cv::Scalar::all(0));
  {
    std::lock_guard lock(mutex_);
    gl_renderer_ = reinterpret_cast<const char*>(glGetString(GL_RENDERER));
    started_ = true;
    cv_.notify_all();
  }

  bool dirty = true;
  while (!stop_) {
    glfwWaitEventsTimeout(kEventWaitS);
    if (glfwWindowShouldClose(window) || close_requested_) {
      spdlog::info("preview window closed; guise goes on without it");
      break;
    }
    bool want_snapshot = false;
    {
      std::lock_guard lock(mutex_);
      if (has_pending_) {
        std::swap(pending_, shown);  // headers only: both stay allocated
        has_pending_ = false;
        dirty = true;
      }
      want_snapshot = snapshot_wanted_;
    }
    if (!dirty && !want_snapshot) continue;
    int fb_w = 0, fb_h = 0;
    glfwGetFramebufferSize(window, &fb_w, &fb_h);
    glViewport(0, 0, fb_w, fb_h);
    glClearColor(0, 0, 0, 1);
    glClear(GL_COLOR_BUFFER_BIT);
    glTexSubImage2D(GL_TEXTURE_2D, 0, 0, 0, format_.width, format_.height, GL_BGR,
                    GL_UNSIGNED_BYTE, shown.data);
    // Image row 0 is the top of the window: flip t.
    glBegin(GL_QUADS);
    glTexCoord2f(0, 1); glVertex2f(-1, -1);
    glTexCoord2f(1, 1); glVertex2f(1, -1);
    glTexCoord2f(1, 0); glVertex2f(1, 1);
    glTexCoord2f(0, 0); glVertex2f(-1, 1);
    glEnd();
    if (want_snapshot) {
      cv::Mat rgb(fb_h, fb_w, CV_8UC3);
      glReadPixels(0, 0, fb_w, fb_h, GL_BGR, GL_UNSIGNED_BYTE, rgb.data);
      cv::flip(rgb, rgb, 0);
      std::lock_guard lock(mutex_);
      snapshot_ = rgb;
      snapshot_wanted_ = false;
      snapshot_ready_ = true;
      cv_.notify_all();
    }
    glfwSwapBuffers(window);
    dirty = false;
  }
  closed_ = true;
  {
    std::lock_guard lock(wake_mutex_);
    glfw_live_ = false;
  }
  glDeleteTextures(1, &texture);
  glfwDestroyWindow(window);
  glfwTerminate();
  std::lock_guard lock(mutex_);
  cv_.notify_all();
}

Result<void> PreviewSink::write(const RenderedFrame& frame) {
  if (closed_) {
    return make_error(Errc::kEndOfStream,
                      "the preview window was closed; guise goes on without the preview");
  }
  const cv::Mat& bgr = frame.pixels();
  if (!frame || bgr.cols != format_.width || bgr.rows != format_.height || bgr.type() != CV_8UC3) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("preview: frame is {}x{}, the preview was opened for {}x{} BGR",
                                  frame ? bgr.cols : 0, frame ? bgr.rows : 0, format_.width,
                                  format_.height));
  }
  {
    std::lock_guard lock(mutex_);
    bgr.copyTo(pending_);  // same size: no allocation
    if (!caption_.empty()) draw_caption(pending_, caption_);
    has_pending_ = true;
  }
  wake();
  return {};
}

void PreviewSink::set_caption(const std::string& text) { caption_ = text; }

std::string PreviewSink::description() const {
  std::lock_guard lock(mutex_);
  return fmt::format("preview {}x{} ({})", format_.width, format_.height, gl_renderer_);
}

void PreviewSink::request_close() {
  close_requested_ = true;
  wake();
}

Result<cv::Mat> PreviewSink::snapshot(std::chrono::milliseconds timeout) {
  std::unique_lock lock(mutex_);
  if (closed_) return make_error(Errc::kEndOfStream, "preview: the window is closed");
  snapshot_wanted_ = true;
  snapshot_ready_ = false;
  lock.unlock();
  wake();
  lock.lock();
  const bool done = cv_.wait_for(lock, timeout, [&] { return snapshot_ready_ || closed_.load(); });
  if (!snapshot_ready_) {
    snapshot_wanted_ = false;
    if (closed_) return make_error(Errc::kEndOfStream, "preview: the window is closed");
    return make_error(Errc::kTimeout, done ? "preview: no snapshot" : "preview: no redraw in time");
  }
  return snapshot_;
}

void PreviewSink::wake() {
  // glfwPostEmptyEvent is thread-safe only while GLFW is initialised.
  std::lock_guard lock(wake_mutex_);
  if (glfw_live_) glfwPostEmptyEvent();
}

}  // namespace guise::io

// The module's one entry point (preview/preview_sink.hpp, kPreviewEntry).
extern "C" guise::io::Sink* guise_preview_open(const guise::io::OutputFormat* format, int* code,
                                               char* error, std::size_t error_size) {
  auto sink = guise::io::PreviewSink::open(*format);
  if (sink) return sink->release();
  *code = static_cast<int>(sink.error().code);
  if (error_size > 0) {
    std::strncpy(error, sink.error().message.c_str(), error_size - 1);
    error[error_size - 1] = '\0';
  }
  return nullptr;
}
