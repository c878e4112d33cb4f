// guisectl annotate INPUT: place the 68 landmarks and the pupils of an avatar by hand in a
// GLFW window and save it as an avatar package (docs/avatar.md). Every behaviour lives in
// avatar::Editor / avatar::Annotation (lib/avatar, tested there); this file only opens the
// window, forwards input and shows the editor's picture.
#include <GLFW/glfw3.h>

#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <regex>
#include <string>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>

#include "avatar/annotation.hpp"
#include "avatar/annotation_editor.hpp"
#include "avatar/load.hpp"
#include "avatar/package.hpp"
#include "command.hpp"
#include "offline.hpp"
#include "track/aligner.hpp"

namespace guise::cli {
namespace {

namespace fs = std::filesystem;
using avatar::EditorKey;

// The window may take this fraction of the screen at most.
constexpr double kMaxScreenFraction = 0.9;

struct AnnotateArgs {
  std::string input;
  std::string name;
  std::string out;
  std::string box;
  std::string keyframe;
  bool force = false;
  bool no_detect = false;
  float pick_radius = 10.f;
};

int report(const Error& e) {
  std::fprintf(stderr, "guisectl annotate: %s\n", e.message.c_str());
  return exit_code_for(e.code);
}

bool is_builtin(const std::string& n) {
  for (const auto& b : avatar::builtin_avatar_names()) {
    if (n == b) return true;
  }
  return false;
}

struct Opened {
  avatar::Annotation annotation;
  fs::path target;
  std::string note;
};

// INPUT: a package folder, a user avatar's name, or an image.
Result<Opened> open_input(const AnnotateArgs& a) {
  std::error_code ec;
  const fs::path user_dir = avatar::default_avatar_dir();
  fs::path package;
  if (fs::is_directory(a.input, ec)) {
    package = a.input;
  } else if (!fs::exists(a.input, ec) && avatar::valid_package_name(a.input) &&
             fs::is_directory(user_dir / a.input, ec)) {
    package = user_dir / a.input;
  } else if (!fs::exists(a.input, ec)) {
    if (is_builtin(a.input)) {
      return make_error(Errc::kInvalidArgument,
                        fmt::format("'{}' is a built-in avatar, drawn from exact landmarks; "
                                    "annotate an image or an avatar package instead", a.input));
    }
    return make_error(Errc::kNotFound,
                      fmt::format("{}: no such image, package folder, or avatar in {}", a.input,
                                  user_dir.string()));
  }
  if (!package.empty()) {
    auto av = avatar::load_package(package);
    if (!av) return av.error();
    if (!a.name.empty()) av->name = a.name;
    const fs::path target = a.out.empty() ? package : fs::path(a.out);
    auto ann = avatar::Annotation::create(std::move(*av), package);
    if (!ann) return ann.error();
    return Opened{std::move(*ann), target, "editing " + package.string()};
  }

  cv::Mat bgr = cv::imread(a.input, cv::IMREAD_COLOR);
  if (bgr.empty()) {
    return make_error(Errc::kCorrupt, fmt::format("{}: cannot read the image (PNG, JPEG, PPM or "
                                                  "BMP expected)", a.input));
  }
  const std::string name = a.name.empty() ? fs::path(a.input).stem().string() : a.name;
  // The name is the package folder's only when --out does not give the folder.
  if (a.out.empty() ? (!avatar::valid_package_name(name) || is_builtin(name)) : name.empty()) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("avatar name '{}': use letters, digits, '.', '_' or '-' (at most "
                                  "64, not starting with '.', not a built-in avatar's name); pass "
                                  "--name NAME", name));
  }
  std::optional<cv::Rect2f> box;
  if (!a.box.empty()) {
    std::smatch m;
    const std::regex num(R"(\s*(-?[0-9.]+)\s*,\s*(-?[0-9.]+)\s*,\s*([0-9.]+)\s*,\s*([0-9.]+)\s*)");
    if (!std::regex_match(a.box, m, num)) {
      return make_error(Errc::kInvalidArgument,
                        fmt::format("--box {}: write X,Y,WIDTH,HEIGHT in image pixels, e.g. "
                                    "40,30,200,240", a.box));
    }
    box = cv::Rect2f(std::stof(m[1]), std::stof(m[2]), std::stof(m[3]), std::stof(m[4]));
  }
  auto tmpl = avatar::frontal_template();
  if (!tmpl) return tmpl.error();
  std::shared_ptr<const track::Aligner> aligner;
  if (!a.no_detect && !box) {
    auto al = track::Aligner::load();
    if (al) {
      aligner = *al;
    } else {
      std::fprintf(stderr, "guisectl annotate: no face tracker (%s); starting from the template\n",
                   al.error().message.c_str());
    }
  }
  auto placed = avatar::initial_placement(bgr, *tmpl, aligner.get(), box);
  if (!placed) return placed.error();
  avatar::Avatar av;
  av.name = name;
  av.image = std::move(bgr);
  av.landmarks = placed->landmarks;
  av.pupils = placed->pupils;
  av.has_pupils = true;
  auto ann = avatar::Annotation::create(std::move(av));
  if (!ann) return ann.error();
  const fs::path target = a.out.empty() ? user_dir / name : fs::path(a.out);
  return Opened{std::move(*ann), target, placed->note};
}

struct Window {
  avatar::Editor* editor = nullptr;
  bool redraw = true;
};

avatar::EditorMods mods_of(int m) {
  return {(m & GLFW_MOD_SHIFT) != 0, (m & GLFW_MOD_CONTROL) != 0};
}

avatar::EditorMods mods_now(GLFWwindow* w) {
  auto down = [&](int k) { return glfwGetKey(w, k) == GLFW_PRESS; };
  return {down(GLFW_KEY_LEFT_SHIFT) || down(GLFW_KEY_RIGHT_SHIFT),
          down(GLFW_KEY_LEFT_CONTROL) || down(GLFW_KEY_RIGHT_CONTROL)};
}

Window& state(GLFWwindow* w) { return *static_cast<Window*>(glfwGetWindowUserPointer(w)); }

// Printable keys (keypad + and - included) come through the character callback, so they
// follow the keyboard layout; named keys and Ctrl combinations through the key callback.
void on_key(GLFWwindow* w, int key, int, int action, int mods) {
  if (action == GLFW_RELEASE) return;
  const avatar::EditorMods m = mods_of(mods);
  EditorKey k = EditorKey::kOther;
  switch (key) {
    case GLFW_KEY_ESCAPE: k = EditorKey::kEscape; break;
    case GLFW_KEY_TAB: k = EditorKey::kTab; break;
    case GLFW_KEY_LEFT: k = EditorKey::kLeft; break;
    case GLFW_KEY_RIGHT: k = EditorKey::kRight; break;
    case GLFW_KEY_UP: k = EditorKey::kUp; break;
    case GLFW_KEY_DOWN: k = EditorKey::kDown; break;
    case GLFW_KEY_DELETE: k = EditorKey::kX; break;
    default:
      if (m.ctrl && key == GLFW_KEY_S) k = EditorKey::kS;
      if (m.ctrl && key == GLFW_KEY_Z) k = EditorKey::kZ;
      if (m.ctrl && key == GLFW_KEY_Y) k = EditorKey::kY;
  }
  if (k != EditorKey::kOther) state(w).redraw |= state(w).editor->on_key(k, m);
}

void on_char(GLFWwindow* w, unsigned int c) {
  EditorKey k = EditorKey::kOther;
  switch (c) {
    case 's': case 'S': k = EditorKey::kS; break;
    case 'q': case 'Q': k = EditorKey::kQ; break;
    case 'z': case 'Z': k = EditorKey::kZ; break;
    case 'y': case 'Y': k = EditorKey::kY; break;
    case 'h': case 'H': case '?': k = EditorKey::kH; break;
    case 'm': case 'M': k = EditorKey::kM; break;
    case 'n': case 'N': k = EditorKey::kN; break;
    case 'b': case 'B': k = EditorKey::kB; break;
    case 'k': case 'K': k = EditorKey::kK; break;
    case 'x': case 'X': k = EditorKey::kX; break;
    case 'f': case 'F': case '0': k = EditorKey::kF; break;
    case '+': case '=': k = EditorKey::kPlus; break;
    case '-': k = EditorKey::kMinus; break;
    default: return;
  }
  state(w).redraw |= state(w).editor->on_key(k, mods_now(w));
}

void on_cursor(GLFWwindow* w, double x, double y) {
  state(w).redraw |= state(w).editor->on_mouse_move({static_cast<float>(x), static_cast<float>(y)});
}

void on_button(GLFWwindow* w, int button, int action, int mods) {
  avatar::EditorButton b = avatar::EditorButton::kLeft;
  if (button == GLFW_MOUSE_BUTTON_RIGHT) b = avatar::EditorButton::kRight;
  else if (button == GLFW_MOUSE_BUTTON_MIDDLE) b = avatar::EditorButton::kMiddle;
  else if (button != GLFW_MOUSE_BUTTON_LEFT) return;
  state(w).redraw |= state(w).editor->on_mouse_button(b, action == GLFW_PRESS, mods_of(mods));
}

void on_scroll(GLFWwindow* w, double, double dy) {
  state(w).redraw |= state(w).editor->on_scroll(static_cast<float>(dy), mods_now(w));
}

void on_size(GLFWwindow* w, int width, int height) {
  state(w).redraw |= state(w).editor->on_resize({width, height});
}

void on_close(GLFWwindow* w) {
  glfwSetWindowShouldClose(w, GLFW_FALSE);  // the editor decides (unsaved changes)
  state(w).redraw |= state(w).editor->on_close_request();
}

std::string g_glfw_error;
void on_glfw_error(int code, const char* text) {
  g_glfw_error = fmt::format("GLFW error {:#x}: {}", code, text ? text : "?");
}

void print_messages(avatar::Editor& e) {
  for (const auto& line : e.take_messages()) std::printf("guisectl annotate: %s\n", line.c_str());
  std::fflush(stdout);
}

int run_window(avatar::Editor& editor, cv::Size size, const std::string& title) {
  GLFWwindow* window = glfwCreateWindow(size.width, size.height, title.c_str(), nullptr, nullptr);
  if (!window) {
    const std::string err = g_glfw_error;
    glfwTerminate();
    return report(make_error(Errc::kUnsupported,
                             fmt::format("cannot open a {}x{} window: {}", size.width, size.height,
                                         err.empty() ? "glfwCreateWindow failed" : err)));
  }
  Window st{&editor, true};
  glfwSetWindowUserPointer(window, &st);
  glfwSetKeyCallback(window, on_key);
  glfwSetCharCallback(window, on_char);
  glfwSetCursorPosCallback(window, on_cursor);
  glfwSetMouseButtonCallback(window, on_button);
  glfwSetScrollCallback(window, on_scroll);
  glfwSetWindowSizeCallback(window, on_size);
  glfwSetWindowCloseCallback(window, on_close);
  glfwMakeContextCurrent(window);
  glfwSwapInterval(1);
  int win_w = 0, win_h = 0;
  glfwGetWindowSize(window, &win_w, &win_h);
  editor.on_resize({win_w, win_h});  // the window manager may not give what was asked

  GLuint texture = 0;
  glGenTextures(1, &texture);
  glBindTexture(GL_TEXTURE_2D, texture);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  glEnable(GL_TEXTURE_2D);
  bool announced = false;
  while (!editor.quit_requested()) {
    if (st.redraw) {
      st.redraw = false;
      const cv::Mat picture = editor.render();  // window-sized, BGR, continuous
      int fb_w = 0, fb_h = 0;
      glfwGetFramebufferSize(window, &fb_w, &fb_h);
      glViewport(0, 0, fb_w, fb_h);
      glTexImage2D(GL_TEXTURE_2D, 0, GL_RGB8, picture.cols, picture.rows, 0, GL_BGR,
                   GL_UNSIGNED_BYTE, picture.data);
      // Row 0 of the picture is the top of the window: flip t.
      glBegin(GL_QUADS);
      glTexCoord2f(0, 1); glVertex2f(-1, -1);
      glTexCoord2f(1, 1); glVertex2f(1, -1);
      glTexCoord2f(1, 0); glVertex2f(1, 1);
      glTexCoord2f(0, 0); glVertex2f(-1, 1);
      glEnd();
      glfwSwapBuffers(window);
      if (!announced) {
        std::printf("guisectl annotate: window open (%dx%d); press h for help\n", win_w, win_h);
        announced = true;
      }
    }
    print_messages(editor);
    glfwWaitEvents();
  }
  print_messages(editor);
  glDeleteTextures(1, &texture);
  glfwDestroyWindow(window);
  glfwTerminate();
  return 0;
}

int run_annotate(const AnnotateArgs& a) {
  // First, so that a missing display is said before seconds of face detection.
  glfwSetErrorCallback(on_glfw_error);
  if (!glfwInit()) {
    return report(make_error(
        Errc::kUnsupported,
        fmt::format("cannot open a window ({}): annotate needs a graphical session; run it "
                    "in a terminal of your X11 desktop (for automated tests only: xvfb-run -a "
                    "guisectl annotate ...)",
                    g_glfw_error.empty() ? "glfwInit failed" : g_glfw_error)));
  }
  auto opened = open_input(a);
  if (!opened) {
    glfwTerminate();
    return report(opened.error());
  }
  const fs::path& target = opened->target;
  // Refused before any work is done in the window, not at the first save.
  if (auto ok = opened->annotation.check_target(target, a.force); !ok) {
    glfwTerminate();
    std::error_code ec;
    const std::string edit = fs::exists(target, ec)
                                 ? fmt::format(" (to edit it: `guisectl annotate {}`)", target.string())
                                 : std::string();
    return report(make_error(ok.error().code, ok.error().message + edit));
  }
  if (auto ok = opened->annotation.select_layer(a.keyframe); !ok) {
    glfwTerminate();
    return report(make_error(ok.error().code, "--keyframe " + ok.error().message));
  }
  std::printf("guisectl annotate: %s; 's' saves to %s\n", opened->note.c_str(), target.c_str());
  if (!a.keyframe.empty() && !opened->annotation.layer().empty()) {
    std::printf("guisectl annotate: editing keyframe '%s'%s\n", a.keyframe.c_str(),
                opened->annotation.layer_exists() ? "" : " (new: it starts as the neutral points)");
  }
  std::fflush(stdout);

  cv::Size max_window(1280, 800);
  if (GLFWmonitor* mon = glfwGetPrimaryMonitor()) {
    if (const GLFWvidmode* mode = glfwGetVideoMode(mon)) {
      max_window = {static_cast<int>(mode->width * kMaxScreenFraction),
                    static_cast<int>(mode->height * kMaxScreenFraction)};
    }
  }
  const cv::Size size = avatar::Editor::preferred_window(opened->annotation.image_size(), max_window);
  avatar::EditorOptions options;
  options.target = target;
  options.force = a.force;
  options.pick_radius_px = a.pick_radius;
  if (auto ok = options.validate(); !ok) {
    glfwTerminate();
    return report(ok.error());
  }
  avatar::Editor editor(std::move(opened->annotation), options, size);
  return run_window(editor, size, "guise annotate - " + editor.annotation().avatar().name);
}

void add_annotate(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<AnnotateArgs>();
  std::string footer = "\nIn the window:\n";
  for (const auto& l : avatar::Editor::key_help()) footer += "  " + l + "\n";
  footer += "\nNeeds a graphical session (X11). Exit status: 0 quit, 64 bad argument or target "
            "exists, 65 unreadable image, 66 not found, 69 no display.\n";
  auto* cmd = app.add_subcommand(
      "annotate", std::string(offline_help("annotate")));
  cmd->add_option("input", args->input,
                  "an image (PNG, JPEG, PPM, BMP), an avatar package folder, or the name of a "
                  "user avatar to edit")
      ->required();
  cmd->add_option("-n,--name", args->name, "avatar name (default: the image's file name)");
  cmd->add_option("-o,--out", args->out,
                  "package folder to save to (default: $XDG_DATA_HOME/guise/avatars/NAME, or "
                  "the package opened)");
  cmd->add_flag("--force", args->force, "replace an existing package at the save folder");
  cmd->add_option("--box", args->box,
                  "X,Y,W,H: fit the template face into this box of the image (skips face "
                  "detection)");
  cmd->add_option("-k,--keyframe", args->keyframe,
                  "start on this expression keyframe (joy, surprise, ...; a new one starts as "
                  "the neutral points) instead of the neutral face; k steps through them");
  cmd->add_flag("--no-detect", args->no_detect,
                "start from the mean face template even if the tracker would find a face");
  cmd->add_option("--pick-radius", args->pick_radius, "how near a click must be to a point, "
                                                      "screen pixels")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  cmd->footer(footer);
  cmd->callback([args, &exit_code] { exit_code = run_annotate(*args); });
}

}  // namespace

GUISE_COMMAND(add_annotate);

}  // namespace guise::cli
