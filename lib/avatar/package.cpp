#include "avatar/package.hpp"

#include "avatar/image_file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <fstream>
#include <sstream>

#include <Eigen/Eigenvalues>
#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "avatar/matte.hpp"
#include "core/expressions.hpp"

namespace guise::avatar {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

constexpr const char* kFixHint =
    "; fix avatar.json (docs/avatar.md) or re-import the image with `guisectl avatar import`";
// A face annotation narrower than this (pixels, smaller spread axis) is degenerate.
constexpr double kMinSpreadPx = 2.0;
// Smaller / larger spread axis below this: the points lie on a line.
constexpr double kMinAxisRatio = 0.05;

struct Ctx {
  std::string origin;
  Error fail(const std::string& path, const std::string& what) const {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("{}: {}: {}{}", origin, path.empty() ? "/" : path, what, kFixHint));
  }
};

bool read_point(const json& v, cv::Point2f& p) {
  if (!v.is_array() || v.size() != 2 || !v[0].is_number() || !v[1].is_number()) return false;
  const double x = v[0].get<double>(), y = v[1].get<double>();
  if (!std::isfinite(x) || !std::isfinite(y)) return false;
  p = {static_cast<float>(x), static_cast<float>(y)};
  return true;
}

bool inside(const cv::Point2f& p, cv::Size s) {
  return p.x >= 0.f && p.y >= 0.f && p.x <= s.width - 1.f && p.y <= s.height - 1.f;
}

Result<cv::Point2f> point_at(const Ctx& c, const json& v, const std::string& path, cv::Size size) {
  cv::Point2f p;
  if (!read_point(v, p)) return c.fail(path, "expected [x, y] numbers");
  if (!inside(p, size)) {
    return c.fail(path, fmt::format("point ({}, {}) is outside the {}x{} image", p.x, p.y,
                                    size.width, size.height));
  }
  return p;
}

Result<Landmarks> landmarks_at(const Ctx& c, const json& v, const std::string& path,
                               cv::Size size) {
  if (!v.is_array()) return c.fail(path, "expected an array of 68 [x, y] points");
  if (v.size() != kNumPoints) {
    return c.fail(path, fmt::format("expected 68 points (iBUG order), found {}", v.size()));
  }
  Landmarks l;
  for (int i = 0; i < kNumPoints; ++i) {
    auto p = point_at(c, v[i], fmt::format("{}/{}", path, i), size);
    if (!p) return p.error();
    l(i, 0) = p->x;
    l(i, 1) = p->y;
  }
  if (auto ok = validate_landmarks(l, size, path); !ok) {
    return make_error(Errc::kInvalidArgument, c.origin + ": " + ok.error().message + kFixHint);
  }
  return l;
}

Result<std::string> string_at(const Ctx& c, const json& obj, const char* key, bool required) {
  const std::string path = std::string("/") + key;
  if (!obj.contains(key)) {
    if (required) return c.fail(path, "missing (a string)");
    return std::string();
  }
  if (!obj[key].is_string()) return c.fail(path, "expected a string");
  return obj[key].get<std::string>();
}

Result<cv::Mat> read_image(const Ctx& c, const fs::path& dir, const std::string& file,
                           const std::string& path, int flags = cv::IMREAD_COLOR) {
  if (file.empty() || fs::path(file).is_absolute() || file.find("..") != std::string::npos ||
      file.find('\0') != std::string::npos) {
    return c.fail(path, "expected a file name inside the package folder");
  }
  const fs::path p = dir / file;
  // Through a symlink the file must still lie inside the folder.
  std::error_code ec;
  const fs::path real_dir = fs::weakly_canonical(dir, ec);
  const fs::path real = fs::weakly_canonical(p, ec);
  const fs::path rel = real.lexically_relative(real_dir);
  if (ec || rel.empty() || *rel.begin() == "..") {
    return c.fail(path, fmt::format("{} leads outside the package folder (a symlink?); put the "
                                    "image itself in the folder",
                                    file));
  }
  auto img = read_image_file(p, flags, "image");
  if (!img) {
    return make_error(img.error().code == Errc::kInvalidArgument ? Errc::kInvalidArgument
                                                                  : Errc::kCorrupt,
                      fmt::format("{}: {}: cannot read the {}; put a PNG or JPEG image in the "
                                  "package folder",
                                  c.origin, path, img.error().message));
  }
  return std::move(*img);
}

std::atomic<unsigned> g_temp_counter{0};

Result<void> write_file(const fs::path& p, const std::string& data) {
  const int fd = ::open(p.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return make_error(Errc::kIo, fmt::format("cannot create {}: {}", p.string(), std::strerror(errno)));
  size_t off = 0;
  while (off < data.size()) {
    const ssize_t n = ::write(fd, data.data() + off, data.size() - off);
    if (n < 0) {
      if (errno == EINTR) continue;
      ::close(fd);
      return make_error(Errc::kIo, fmt::format("cannot write {}: {}", p.string(), std::strerror(errno)));
    }
    off += static_cast<size_t>(n);
  }
  const bool ok = ::fsync(fd) == 0;
  ::close(fd);
  if (!ok) return make_error(Errc::kIo, fmt::format("cannot sync {}", p.string()));
  return {};
}

void sync_dir(const fs::path& d) {
  const int fd = ::open(d.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd >= 0) {
    ::fsync(fd);
    ::close(fd);
  }
}

json point_json(float x, float y) { return json::array({x, y}); }

json landmarks_json(const Landmarks& l) {
  json a = json::array();
  for (int i = 0; i < kNumPoints; ++i) a.push_back(point_json(l(i, 0), l(i, 1)));
  return a;
}

}  // namespace

Result<void> validate_landmarks(const Landmarks& l, cv::Size size, const std::string& where) {
  for (int i = 0; i < kNumPoints; ++i) {
    if (!std::isfinite(l(i, 0)) || !std::isfinite(l(i, 1))) {
      return make_error(Errc::kInvalidArgument, fmt::format("{}/{}: not a finite number", where, i));
    }
    if (!inside({l(i, 0), l(i, 1)}, size)) {
      return make_error(Errc::kInvalidArgument,
                        fmt::format("{}/{}: point ({}, {}) is outside the {}x{} image", where, i,
                                    l(i, 0), l(i, 1), size.width, size.height));
    }
  }
  const Eigen::Matrix<double, kNumPoints, 2> d =
      l.cast<double>().rowwise() - l.cast<double>().colwise().mean();
  const Eigen::Matrix2d cov = d.transpose() * d / kNumPoints;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(cov);
  const double lo = std::sqrt(std::max(es.eigenvalues()(0), 0.0));
  const double hi = std::sqrt(std::max(es.eigenvalues()(1), 0.0));
  if (hi < kMinSpreadPx || lo < kMinAxisRatio * hi) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("{}: degenerate annotation: the 68 points lie on a line or a "
                                  "dot (spread {:.2f} x {:.2f} px); annotate the whole face",
                                  where, hi, lo));
  }
  return {};
}

Result<Avatar> parse_package(const std::string& text, const fs::path& dir, const std::string& origin) {
  const Ctx c{origin};
  json j;
  try {
    j = json::parse(text);
  } catch (const json::parse_error& e) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("{}: not valid JSON (byte {}): {}{}", origin, e.byte, e.what(), kFixHint));
  } catch (const json::exception& e) {  // e.g. a number too large for a double
    return make_error(Errc::kInvalidArgument,
                      fmt::format("{}: not valid JSON: {}{}", origin, e.what(), kFixHint));
  }
  if (!j.is_object()) return c.fail("", "expected a JSON object");
  if (!j.contains("version")) return c.fail("/version", fmt::format("missing (expected {})", kPackageVersion));
  if (!j["version"].is_number_integer() || j["version"].get<long long>() != kPackageVersion) {
    return c.fail("/version", fmt::format("unsupported version {} (this guise reads version {})",
                                          j["version"].dump(), kPackageVersion));
  }
  Avatar a;
  auto name = string_at(c, j, "name", true);
  if (!name) return name.error();
  if (name->empty()) return c.fail("/name", "must not be empty");
  a.name = *name;
  auto author = string_at(c, j, "author", false);
  if (!author) return author.error();
  a.author = *author;
  auto licence = string_at(c, j, "licence", false);
  if (!licence) return licence.error();
  a.licence = *licence;
  auto image_file = string_at(c, j, "image", true);
  if (!image_file) return image_file.error();
  if (!j.contains("landmarks")) return c.fail("/landmarks", "missing (68 [x, y] points in iBUG order)");
  auto image = read_image(c, dir, *image_file, "/image");
  if (!image) return image.error();
  a.image = std::move(*image);
  const cv::Size size = a.image.size();
  auto lm = landmarks_at(c, j["landmarks"], "/landmarks", size);
  if (!lm) return lm.error();
  a.landmarks = *lm;

  if (j.contains("pupils")) {
    const json& p = j["pupils"];
    if (!p.is_object()) return c.fail("/pupils", "expected {\"right\": {...}, \"left\": {...}}");
    const char* eyes[2] = {"right", "left"};
    for (int e = 0; e < 2; ++e) {
      const std::string path = std::string("/pupils/") + eyes[e];
      if (!p.contains(eyes[e]) || !p[eyes[e]].is_object()) {
        return c.fail(path, "missing (an object with \"centre\" and \"radius\")");
      }
      const json& eye = p[eyes[e]];
      if (!eye.contains("centre")) return c.fail(path + "/centre", "missing ([x, y])");
      auto ctr = point_at(c, eye["centre"], path + "/centre", size);
      if (!ctr) return ctr.error();
      if (!eye.contains("radius") || !eye["radius"].is_number()) {
        return c.fail(path + "/radius", "expected a number of pixels");
      }
      const double r = eye["radius"].get<double>();
      if (!std::isfinite(r) || r <= 0 || r > std::max(size.width, size.height)) {
        return c.fail(path + "/radius", fmt::format("radius {} is not a positive size within the image", r));
      }
      a.pupils[e] = {*ctr, static_cast<float>(r)};
    }
    a.has_pupils = true;
  }
  if (j.contains("mouth_interior")) {
    const json& m = j["mouth_interior"];
    if (!m.is_array() || m.size() < 3) {
      return c.fail("/mouth_interior", "expected an array of at least 3 [x, y] points");
    }
    for (size_t i = 0; i < m.size(); ++i) {
      auto p = point_at(c, m[i], fmt::format("/mouth_interior/{}", i), size);
      if (!p) return p.error();
      a.mouth_interior.push_back(*p);
    }
  }
  if (j.contains("background")) {
    const json& b = j["background"];
    if (!b.is_object() || !b.contains("mode") || !b["mode"].is_string()) {
      return c.fail("/background/mode", "expected \"keep\", \"blur\", \"colour\" or \"image\"");
    }
    const std::string mode = b["mode"].get<std::string>();
    if (mode == "keep") {
      a.background = BackgroundMode::kKeep;
    } else if (mode == "blur") {
      a.background = BackgroundMode::kBlur;
    } else if (mode == "colour") {
      a.background = BackgroundMode::kColour;
      const json* col = b.contains("colour") ? &b["colour"] : nullptr;
      if (!col || !col->is_array() || col->size() != 3) {
        return c.fail("/background/colour", "expected [r, g, b], each 0-255");
      }
      int rgb[3];
      for (int k = 0; k < 3; ++k) {
        if (!(*col)[k].is_number_integer() || (*col)[k].get<long long>() < 0 ||
            (*col)[k].get<long long>() > 255) {
          return c.fail(fmt::format("/background/colour/{}", k), "expected an integer 0-255");
        }
        rgb[k] = static_cast<int>((*col)[k].get<long long>());
      }
      a.background_colour = cv::Scalar(rgb[2], rgb[1], rgb[0]);
    } else if (mode == "image") {
      a.background = BackgroundMode::kImage;
      if (!b.contains("image") || !b["image"].is_string()) {
        return c.fail("/background/image", "missing (a file name in the package folder)");
      }
      auto bg = read_image(c, dir, b["image"].get<std::string>(), "/background/image");
      if (!bg) return bg.error();
      a.background_image = std::move(*bg);
    } else {
      return c.fail("/background/mode",
                    fmt::format("unknown mode \"{}\" (expected keep, blur, colour or image)", mode));
    }
  }
  if (j.contains("keyframes")) {
    const json& k = j["keyframes"];
    if (!k.is_object()) return c.fail("/keyframes", "expected {\"NAME\": [68 [x, y] points], ...}");
    for (const auto& [kname, pts] : k.items()) {
      if (!valid_keyframe_name(kname)) {
        return c.fail("/keyframes/" + kname, fmt::format("a keyframe name is {}", kKeyframeNameRule));
      }
      auto l = landmarks_at(c, pts, "/keyframes/" + kname, size);
      if (!l) return l.error();
      a.keyframes.push_back({kname, *l});
    }
  }
  if (j.contains("matte")) {
    if (!j["matte"].is_string()) return c.fail("/matte", "expected a file name (an 8-bit grey PNG)");
    auto m = read_image(c, dir, j["matte"].get<std::string>(), "/matte", cv::IMREAD_UNCHANGED);
    if (!m) return m.error();
    if (auto ok = validate_matte(*m, size, "/matte"); !ok) {
      return make_error(Errc::kInvalidArgument,
                        fmt::format("{}: {}; save it as an 8-bit grey PNG of the image's size "
                                    "(255 = person), or remove the \"matte\" key to have it "
                                    "recomputed (docs/avatar.md)", origin, ok.error().message));
    }
    a.matte = std::move(*m);
  } else {
    // Packages from before the matte: computed in memory (a fraction of a second), never
    // written back; re-import or save from `guisectl annotate` to store it.
    if (auto m = compute_matte(a.image, a.landmarks); m) a.matte = std::move(*m);
  }
  return a;
}

Result<Avatar> load_package(const fs::path& dir) {
  const fs::path file = dir / kPackageFile;
  std::ifstream in(file, std::ios::binary);
  if (!in) {
    return make_error(Errc::kNotFound,
                      fmt::format("{}: cannot open; an avatar package is a folder with {} and "
                                  "its image (docs/avatar.md)", file.string(), kPackageFile));
  }
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_package(ss.str(), dir, file.string());
}

std::string package_json(const Avatar& a, const std::string& image_file) {
  json j;
  j["version"] = kPackageVersion;
  j["name"] = a.name;
  j["author"] = a.author;
  j["licence"] = a.licence;
  j["image"] = image_file;
  j["landmarks"] = landmarks_json(a.landmarks);
  if (a.has_pupils) {
    const char* eyes[2] = {"right", "left"};
    for (int e = 0; e < 2; ++e) {
      j["pupils"][eyes[e]] = {{"centre", point_json(a.pupils[e].centre.x, a.pupils[e].centre.y)},
                              {"radius", a.pupils[e].radius}};
    }
  }
  if (!a.mouth_interior.empty()) {
    json m = json::array();
    for (const auto& p : a.mouth_interior) m.push_back(point_json(p.x, p.y));
    j["mouth_interior"] = m;
  }
  switch (a.background) {
    case BackgroundMode::kKeep: j["background"] = {{"mode", "keep"}}; break;
    case BackgroundMode::kBlur: j["background"] = {{"mode", "blur"}}; break;
    case BackgroundMode::kColour:
      j["background"] = {{"mode", "colour"},
                         {"colour", json::array({static_cast<int>(a.background_colour[2]),
                                                 static_cast<int>(a.background_colour[1]),
                                                 static_cast<int>(a.background_colour[0])})}};
      break;
    case BackgroundMode::kImage: j["background"] = {{"mode", "image"}, {"image", "background.png"}}; break;
  }
  if (!a.matte.empty()) j["matte"] = "matte.png";
  if (!a.keyframes.empty()) {
    json k = json::object();
    for (const auto& kf : a.keyframes) k[kf.name] = landmarks_json(kf.landmarks);
    j["keyframes"] = k;
  }
  return j.dump(1) + "\n";
}

bool valid_package_name(std::string_view name) {
  if (name.empty() || name.size() > 64 || name[0] == '.') return false;
  for (char ch : name) {
    const bool ok = (ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') || (ch >= '0' && ch <= '9') ||
                    ch == '.' || ch == '_' || ch == '-';
    if (!ok) return false;
  }
  return true;
}

Result<fs::path> save_package(const Avatar& a, const fs::path& user_dir, std::string_view folder_name,
                              bool overwrite) {
  if (!valid_package_name(folder_name)) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("avatar name '{}': use letters, digits, '.', '_' or '-' (at most "
                                  "64, not starting with '.'); pass another --name", folder_name));
  }
  if (a.image.empty() || a.image.type() != CV_8UC3) {
    return make_error(Errc::kInvalidArgument, fmt::format("avatar '{}': no 8-bit BGR image to save", a.name));
  }
  if (auto ok = validate_landmarks(a.landmarks, a.image.size(), "/landmarks"); !ok) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("avatar '{}' not saved: {}", a.name, ok.error().message));
  }
  for (std::size_t i = 0; i < a.keyframes.size(); ++i) {
    const Keyframe& k = a.keyframes[i];
    if (!valid_keyframe_name(k.name)) {
      return make_error(Errc::kInvalidArgument,
                        fmt::format("avatar '{}' not saved: keyframe name '{}': use {}", a.name,
                                    k.name, kKeyframeNameRule));
    }
    for (std::size_t j = 0; j < i; ++j) {
      if (a.keyframes[j].name == k.name) {
        return make_error(Errc::kInvalidArgument,
                          fmt::format("avatar '{}' not saved: two keyframes are named '{}'; an "
                                      "expression has one keyframe", a.name, k.name));
      }
    }
    if (auto ok = validate_landmarks(k.landmarks, a.image.size(), "/keyframes/" + k.name); !ok) {
      return make_error(Errc::kInvalidArgument,
                        fmt::format("avatar '{}' not saved: {}", a.name, ok.error().message));
    }
  }
  if (!a.matte.empty()) {
    if (auto ok = validate_matte(a.matte, a.image.size(), "/matte"); !ok) {
      return make_error(Errc::kInvalidArgument,
                        fmt::format("avatar '{}' not saved: {}", a.name, ok.error().message));
    }
  }
  if (a.background == BackgroundMode::kImage && a.background_image.empty()) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("avatar '{}': background mode image without an image", a.name));
  }
  std::error_code ec;
  const fs::path target = user_dir / std::string(folder_name);
  const bool exists = fs::exists(target, ec);
  if (exists && !overwrite) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("avatar package {} already exists; choose another --name or "
                                  "remove it first", target.string()));
  }
  const bool made_dir = !fs::exists(user_dir, ec);
  if (made_dir && !fs::create_directories(user_dir, ec)) {
    return make_error(Errc::kIo, fmt::format("cannot create avatar folder {}: {}", user_dir.string(),
                                             ec.message()));
  }
  const std::string tag = fmt::format("{}-{}", ::getpid(), g_temp_counter.fetch_add(1));
  const fs::path temp = user_dir / fmt::format(".{}.tmp-{}", folder_name, tag);
  auto cleanup = [&](Error e) -> Error {
    std::error_code ig;
    fs::remove_all(temp, ig);
    if (made_dir) fs::remove(user_dir, ig);
    return e;
  };
  if (!fs::create_directory(temp, ec)) {
    return cleanup(make_error(Errc::kIo, fmt::format("cannot create {}: {}", temp.string(), ec.message())));
  }
  auto write_png = [&](const cv::Mat& img, const char* file) -> Result<void> {
    std::vector<uchar> buf;
    if (!cv::imencode(".png", img, buf)) {
      return make_error(Errc::kIo, fmt::format("cannot encode {} as PNG", file));
    }
    return write_file(temp / file, std::string(buf.begin(), buf.end()));
  };
  if (auto r = write_png(a.image, "image.png"); !r) return cleanup(r.error());
  if (a.background == BackgroundMode::kImage) {
    if (auto r = write_png(a.background_image, "background.png"); !r) return cleanup(r.error());
  }
  if (!a.matte.empty()) {
    if (auto r = write_png(a.matte, "matte.png"); !r) return cleanup(r.error());
  }
  if (auto r = write_file(temp / kPackageFile, package_json(a, "image.png")); !r) return cleanup(r.error());
  sync_dir(temp);
  if (exists) {
    const fs::path old = user_dir / fmt::format(".{}.old-{}", folder_name, tag);
    fs::rename(target, old, ec);
    if (ec) {
      return cleanup(make_error(Errc::kIo, fmt::format("cannot replace {}: {}", target.string(), ec.message())));
    }
    fs::rename(temp, target, ec);
    if (ec) {
      std::error_code ig;
      fs::rename(old, target, ig);  // put the previous package back
      return cleanup(make_error(Errc::kIo, fmt::format("cannot replace {}: {}", target.string(), ec.message())));
    }
    fs::remove_all(old, ec);
  } else {
    fs::rename(temp, target, ec);
    if (ec) {
      return cleanup(make_error(Errc::kIo, fmt::format("cannot create {}: {}", target.string(), ec.message())));
    }
  }
  sync_dir(user_dir);
  return target;
}

}  // namespace guise::avatar
