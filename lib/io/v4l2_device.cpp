#include "io/v4l2_device.hpp"

#include <fcntl.h>
#include <linux/videodev2.h>
#include <sys/ioctl.h>
#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <functional>

#include <fmt/format.h>

namespace guise::io::v4l2 {
namespace {

std::string cstr(const std::uint8_t* s, std::size_t n) {
  const auto* c = reinterpret_cast<const char*>(s);
  return std::string(c, strnlen(c, n));
}

int node_number(const std::string& path) {
  const auto name = std::filesystem::path(path).filename().string();
  try {
    return std::stoi(name.substr(5));
  } catch (...) {
    return 1 << 30;
  }
}

double interval_fps(const v4l2_fract& f) {
  return f.numerator == 0 ? 0.0 : static_cast<double>(f.denominator) / f.numerator;
}

void add_intervals(int fd, std::uint32_t fourcc, int w, int h, const CaptureRequest& hint,
                   std::vector<OfferedMode>& out) {
  v4l2_frmivalenum iv{};
  iv.pixel_format = fourcc;
  iv.width = static_cast<std::uint32_t>(w);
  iv.height = static_cast<std::uint32_t>(h);
  bool any = false;
  for (iv.index = 0; xioctl(fd, VIDIOC_ENUM_FRAMEINTERVALS, &iv) == 0; ++iv.index) {
    any = true;
    if (iv.type == V4L2_FRMIVAL_TYPE_DISCRETE) {
      out.push_back({fourcc, w, h, interval_fps(iv.discrete)});
      continue;
    }
    // Continuous/stepwise: max interval = slowest rate, min interval = fastest.
    const double lo = interval_fps(iv.stepwise.max), hi = interval_fps(iv.stepwise.min);
    out.push_back({fourcc, w, h, lo});
    out.push_back({fourcc, w, h, hi});
    if (hint.fps > lo && hint.fps < hi) out.push_back({fourcc, w, h, hint.fps});
    break;
  }
  // Drivers without interval enumeration (v4l2loopback for some formats): the rate is
  // whatever the producer sends; report the current one from G_PARM.
  if (!any) {
    v4l2_streamparm parm{};
    parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    double fps = 0;
    if (xioctl(fd, VIDIOC_G_PARM, &parm) == 0) fps = interval_fps(parm.parm.capture.timeperframe);
    out.push_back({fourcc, w, h, fps > 0 ? fps : hint.fps});
  }
}

int clamp_step(int v, int lo, int hi, int step) {
  v = std::clamp(v, lo, hi);
  if (step > 1) v = lo + (v - lo) / step * step;
  return v;
}

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

}  // namespace

std::optional<std::string> find_by_card(std::span<const DeviceCaps> devices,
                                        const std::string& name) {
  const std::string want = lower(name);
  const auto exact = [&](const DeviceCaps& d) { return d.card == name; };
  const auto caseless = [&](const DeviceCaps& d) { return lower(d.card) == want; };
  const auto part = [&](const DeviceCaps& d) {
    return !want.empty() && lower(d.card).find(want) != std::string::npos;
  };
  for (const bool need_capture : {true, false}) {
    for (const auto& match : {std::function<bool(const DeviceCaps&)>(exact), {caseless}, {part}}) {
      for (const auto& d : devices) {
        if ((!need_capture || d.capture()) && match(d)) return d.path;
      }
    }
  }
  return std::nullopt;
}

std::optional<std::string> pick_reopen_device(std::span<const DeviceCaps> devices,
                                              const std::string& card,
                                              const std::string& bus_info,
                                              const std::string& old_path) {
  for (const auto& d : devices) {
    if (d.capture() && d.card == card && d.bus_info == bus_info) return d.path;
  }
  for (const auto& d : devices) {
    if (d.capture() && d.card == card) return d.path;
  }
  for (const auto& d : devices) {
    if (d.capture() && d.path == old_path) return d.path;
  }
  return std::nullopt;
}

std::vector<DeviceCaps> without_stale_loopbacks(std::span<const DeviceCaps> devices) {
  std::vector<DeviceCaps> out;
  for (const auto& d : devices) {
    if (!d.loopback_without_producer()) out.push_back(d);
  }
  return out;
}

bool DeviceCaps::capture() const { return (device_caps & V4L2_CAP_VIDEO_CAPTURE) != 0; }
bool DeviceCaps::capture_mplane() const {
  return !capture() && (device_caps & V4L2_CAP_VIDEO_CAPTURE_MPLANE) != 0;
}
bool DeviceCaps::output() const { return (device_caps & V4L2_CAP_VIDEO_OUTPUT) != 0; }
bool DeviceCaps::streaming() const { return (device_caps & V4L2_CAP_STREAMING) != 0; }

std::string DeviceCaps::describe() const {
  return fmt::format("{} ({}, {})", path, card, driver);
}

int xioctl(int fd, unsigned long request, void* arg) {
  int r;
  do {
    r = ::ioctl(fd, request, arg);
  } while (r == -1 && errno == EINTR);
  return r;
}

std::string errno_string(int err) { return std::strerror(err); }

std::vector<std::string> list_video_nodes() {
  std::vector<std::string> nodes;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator("/dev", ec)) {
    const auto name = e.path().filename().string();
    if (name.rfind("video", 0) == 0 && name.size() > 5 &&
        std::all_of(name.begin() + 5, name.end(), [](char c) { return c >= '0' && c <= '9'; })) {
      nodes.push_back(e.path().string());
    }
  }
  std::sort(nodes.begin(), nodes.end(),
            [](const auto& a, const auto& b) { return node_number(a) < node_number(b); });
  return nodes;
}

Result<UniqueFd> open_node(const std::string& path) {
  UniqueFd fd(::open(path.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC));
  if (!fd) {
    const int err = errno;
    switch (err) {
      case ENOENT:
      case ENODEV:
      case ENXIO:
        return make_error(Errc::kNotFound, fmt::format("'{}' does not exist; {}", path,
                                                       describe_cameras()));
      case EACCES:
      case EPERM:
        return make_error(Errc::kIo,
                          fmt::format("'{}': permission denied; add your user to the 'video' "
                                      "group (sudo usermod -aG video $USER) and log in again",
                                      path));
      case EBUSY:
        return make_error(Errc::kBusy,
                          fmt::format("'{}' is busy: another program is using the camera; close "
                                      "it (fuser -v {} shows which) and try again",
                                      path, path));
      default:
        return make_error(Errc::kIo, fmt::format("cannot open '{}': {}", path, errno_string(err)));
    }
  }
  struct stat st{};
  if (::fstat(fd.get(), &st) == 0 && !S_ISCHR(st.st_mode)) {
    const char* what = S_ISREG(st.st_mode)   ? "a regular file"
                       : S_ISDIR(st.st_mode) ? "a directory"
                                             : "not a device";
    return make_error(Errc::kUnsupported,
                      fmt::format("'{}' is not a V4L2 device (it is {}); give a /dev/videoN node "
                                  "or a camera name; {}",
                                  path, what, describe_cameras()));
  }
  return fd;
}


namespace {
/// The caps of \p path from its VIDIOC_QUERYCAP answer (device_caps when the driver has them).
DeviceCaps caps_from(const std::string& path, const v4l2_capability& cap) {
  DeviceCaps caps;
  caps.path = path;
  caps.driver = cstr(cap.driver, sizeof cap.driver);
  caps.card = cstr(cap.card, sizeof cap.card);
  caps.bus_info = cstr(cap.bus_info, sizeof cap.bus_info);
  caps.capabilities = cap.capabilities;
  caps.device_caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
  return caps;
}
}  // namespace

Result<DeviceCaps> query_caps(int fd, const std::string& path) {
  v4l2_capability cap{};
  if (xioctl(fd, VIDIOC_QUERYCAP, &cap) != 0) {
    const int err = errno;
    return make_error(Errc::kUnsupported,
                      fmt::format("'{}' is not a V4L2 device (VIDIOC_QUERYCAP: {}); give a "
                                  "/dev/videoN node or a camera name; {}",
                                  path, errno_string(err), describe_cameras()));
  }
  return caps_from(path, cap);
}

std::vector<DeviceCaps> scan_devices() {
  std::vector<DeviceCaps> out;
  for (const auto& node : list_video_nodes()) {
    UniqueFd fd(::open(node.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC));
    if (!fd) continue;
    v4l2_capability cap{};
    if (xioctl(fd.get(), VIDIOC_QUERYCAP, &cap) != 0) continue;
    out.push_back(caps_from(node, cap));
  }
  return out;
}

std::string describe_cameras() {
  std::string list;
  for (const auto& d : scan_devices()) {
    if (!d.capture() || d.loopback()) continue;
    if (!list.empty()) list += ", ";
    list += d.describe();
  }
  if (list.empty()) {
    return "there is no V4L2 camera on this machine (is it plugged in? `v4l2-ctl "
           "--list-devices` lists cameras); without one, use --source replay:FILE";
  }
  return "cameras here: " + list;
}

std::vector<OfferedMode> enumerate_modes(int fd, const CaptureRequest& hint) {
  std::vector<OfferedMode> out;
  v4l2_fmtdesc fd_desc{};
  fd_desc.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  for (fd_desc.index = 0; xioctl(fd, VIDIOC_ENUM_FMT, &fd_desc) == 0; ++fd_desc.index) {
    const std::uint32_t fourcc = fd_desc.pixelformat;
    v4l2_frmsizeenum fs{};
    fs.pixel_format = fourcc;
    bool any = false;
    for (fs.index = 0; xioctl(fd, VIDIOC_ENUM_FRAMESIZES, &fs) == 0; ++fs.index) {
      any = true;
      if (fs.type == V4L2_FRMSIZE_TYPE_DISCRETE) {
        add_intervals(fd, fourcc, static_cast<int>(fs.discrete.width),
                      static_cast<int>(fs.discrete.height), hint, out);
        continue;
      }
      const auto& sw = fs.stepwise;
      const int wmin = static_cast<int>(sw.min_width), wmax = static_cast<int>(sw.max_width);
      const int hmin = static_cast<int>(sw.min_height), hmax = static_cast<int>(sw.max_height);
      add_intervals(fd, fourcc, wmin, hmin, hint, out);
      add_intervals(fd, fourcc, wmax, hmax, hint, out);
      add_intervals(fd, fourcc,
                    clamp_step(hint.width, wmin, wmax, static_cast<int>(sw.step_width)),
                    clamp_step(hint.height, hmin, hmax, static_cast<int>(sw.step_height)), hint,
                    out);
      break;
    }
    if (!any) {
      // No size enumeration (v4l2loopback): the current format is the only one.
      v4l2_format f{};
      f.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      if (xioctl(fd, VIDIOC_G_FMT, &f) == 0 && f.fmt.pix.pixelformat == fourcc) {
        add_intervals(fd, fourcc, static_cast<int>(f.fmt.pix.width),
                      static_cast<int>(f.fmt.pix.height), hint, out);
      }
    }
  }
  return out;
}

}  // namespace guise::io::v4l2
