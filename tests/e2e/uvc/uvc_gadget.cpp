// uvc_gadget: the device half of the emulated USB webcam of tests/e2e/uvc. In the guest,
// the UVC gadget function (usb_f_uvc, made in configfs by guest-test) sits on dummy_hcd's
// device controller; the kernel's own uvcvideo drives it from the host side of the same
// software bus. The function leaves the UVC class requests and the frames to a program
// like this one, on the gadget's video output node:
//   - UVC_EVENT_SETUP / UVC_EVENT_DATA: the host's class requests. PROBE and COMMIT of the
//     streaming interface negotiate format, frame size and interval; answered from the
//     formats and frames configured in configfs (read from --function, so nothing is
//     written down twice). Requests to the control interface's units get plausible
//     answers (brightness, auto-exposure mode: the default descriptors' two controls).
//   - UVC_EVENT_STREAMON / STREAMOFF: the host selected the streaming alternate setting
//     (or left it): set the committed format, map 4 buffers, stream.
//   - frames: the sample clip, YUYV (one file of 640x480 frames, scaled to the committed
//     size) or MJPEG (one file of concatenated JPEGs per size, encoded on the host),
//     paced at the committed frame interval.
// The function's unbind (`echo "" > UDC`, an unplug) waits until every opener has
// closed the node, without a timeout: so on ENODEV, or an error poll with no event,
// this program closes the node and exits at once.
//
//   uvc_gadget --function DIR [--node /dev/videoN] --yuyv WxH FILE [--mjpeg WxH FILE]...
//              [--status FILE]
// DIR is the function's configfs directory (.../functions/uvc.0); the node defaults to
// the video node named after the UDC ("dummy_udc"). --status FILE is rewritten at
// each stream off: "streams=N last=FORMAT WxH frames=F seconds=S fps=R interval_fps=I".
// Log lines go to stderr ("uvc_gadget: ..."). SIGUSR1 stalls the stream: the device stays,
// but no frame is sent until the host stops the stream and starts it again.
#include <fcntl.h>
#include <linux/usb/ch9.h>
#include <linux/usb/g_uvc.h>
#include <linux/usb/video.h>
#include <linux/videodev2.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdarg>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <optional>
#include <span>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

constexpr unsigned kBuffers = 4;
volatile std::sig_atomic_t g_stop = 0;
volatile std::sig_atomic_t g_stall = 0;
void on_signal(int) { g_stop = 1; }
void on_stall(int) { g_stall = 1; }

void say(const char* format, ...) {
  std::va_list args;
  va_start(args, format);
  std::fputs("uvc_gadget: ", stderr);
  std::vfprintf(stderr, format, args);
  std::fputc('\n', stderr);
  va_end(args);
}

int xioctl(int fd, unsigned long req, void* arg) {
  int r;
  do r = ioctl(fd, req, arg);
  while (r < 0 && errno == EINTR);
  return r;
}

std::string read_text(const fs::path& p) {
  std::ifstream in(p);
  return {std::istreambuf_iterator<char>(in), {}};
}
unsigned read_uint(const fs::path& p) { return std::strtoul(read_text(p).c_str(), nullptr, 0); }

// The file mapped, not read: the program starts at every plug-in, and reading tens of MB
// under emulation would delay the webcam's enumeration by seconds.
std::span<const unsigned char> map_file(const std::string& path) {
  const int fd = open(path.c_str(), O_RDONLY);
  if (fd < 0) {
    say("cannot open %s: %s", path.c_str(), std::strerror(errno));
    std::exit(2);
  }
  const off_t size = lseek(fd, 0, SEEK_END);
  void* p = size > 0 ? mmap(nullptr, size, PROT_READ, MAP_PRIVATE, fd, 0) : MAP_FAILED;
  close(fd);
  if (p == MAP_FAILED) {
    say("cannot map %s (%lld bytes)", path.c_str(), static_cast<long long>(size));
    std::exit(2);
  }
  return {static_cast<const unsigned char*>(p), static_cast<size_t>(size)};
}

// --- what configfs says the camera offers ------------------------------------------------
struct FrameDesc {
  unsigned index = 0, width = 0, height = 0, max_size = 0, default_interval = 0;
  std::vector<unsigned> intervals;  // 100 ns units, as listed
};
struct FormatDesc {
  unsigned index = 0;
  bool mjpeg = false;
  std::vector<FrameDesc> frames;
  const FrameDesc* frame(unsigned i) const {
    for (const auto& f : frames)
      if (f.index == i) return &f;
    return nullptr;
  }
};

std::vector<FormatDesc> read_formats(const fs::path& function) {
  std::vector<FormatDesc> formats;
  const fs::path header = function / "streaming/header/h";
  for (const auto& link : fs::directory_iterator(header)) {
    if (!fs::is_symlink(link.path())) continue;
    const fs::path dir = fs::canonical(link.path());
    FormatDesc f;
    f.index = read_uint(dir / "bFormatIndex");
    f.mjpeg = dir.parent_path().filename() == "mjpeg";
    for (const auto& e : fs::directory_iterator(dir)) {
      if (!e.is_directory() || !fs::exists(e.path() / "wWidth")) continue;
      FrameDesc fr;
      fr.index = read_uint(e.path() / "bFrameIndex");
      fr.width = read_uint(e.path() / "wWidth");
      fr.height = read_uint(e.path() / "wHeight");
      fr.max_size = read_uint(e.path() / "dwMaxVideoFrameBufferSize");
      fr.default_interval = read_uint(e.path() / "dwDefaultFrameInterval");
      std::istringstream lines(read_text(e.path() / "dwFrameInterval"));
      for (unsigned v; lines >> v;) fr.intervals.push_back(v);
      f.frames.push_back(fr);
    }
    std::sort(f.frames.begin(), f.frames.end(),
              [](const auto& a, const auto& b) { return a.index < b.index; });
    formats.push_back(f);
  }
  std::sort(formats.begin(), formats.end(),
            [](const auto& a, const auto& b) { return a.index < b.index; });
  return formats;
}

// --- the frames ----------------------------------------------------------------------------
struct Clip {
  unsigned yuyv_w = 0, yuyv_h = 0;
  std::span<const unsigned char> yuyv;  // frames of yuyv_w x yuyv_h, back to back
  size_t yuyv_frames = 0;
  std::map<std::pair<unsigned, unsigned>, std::vector<std::span<const unsigned char>>> jpegs;
};

// JPEG frames of an ffmpeg -f mjpeg stream: each begins with SOI (ff d8) and another marker
std::vector<std::span<const unsigned char>> split_jpegs(std::span<const unsigned char> all) {
  std::vector<size_t> starts;
  for (size_t i = 0; i + 2 < all.size(); ++i)
    if (all[i] == 0xff && all[i + 1] == 0xd8 && all[i + 2] == 0xff) starts.push_back(i);
  std::vector<std::span<const unsigned char>> out;
  for (size_t k = 0; k < starts.size(); ++k) {
    const size_t end = k + 1 < starts.size() ? starts[k + 1] : all.size();
    out.push_back(all.subspan(starts[k], end - starts[k]));
  }
  return out;
}

// Frame k of the YUYV clip at w x h, nearest neighbour per 2-pixel macropixel.
void fill_yuyv(const Clip& clip, size_t k, unsigned w, unsigned h, unsigned char* out) {
  const unsigned char* src = clip.yuyv.data() + (k % clip.yuyv_frames) * clip.yuyv_w * clip.yuyv_h * 2;
  if (w == clip.yuyv_w && h == clip.yuyv_h) {
    std::memcpy(out, src, size_t(w) * h * 2);
    return;
  }
  for (unsigned y = 0; y < h; ++y) {
    const unsigned char* row = src + size_t(y * clip.yuyv_h / h) * clip.yuyv_w * 2;
    unsigned char* o = out + size_t(y) * w * 2;
    for (unsigned x = 0; x < w; x += 2) {
      const unsigned sx = (x * clip.yuyv_w / w) & ~1u;
      std::memcpy(o + 2 * x, row + 2 * sx, 4);
    }
  }
}

// --- the gadget --------------------------------------------------------------------------
class Gadget {
 public:
  Gadget(int fd, std::vector<FormatDesc> formats, unsigned streaming_intf, unsigned max_payload,
         const Clip& clip, std::string status)
      : fd_(fd), formats_(std::move(formats)), streaming_intf_(streaming_intf),
        max_payload_(max_payload), clip_(clip), status_(std::move(status)) {
    probe_ = defaults();
    commit_ = probe_;
  }
  int run();

 private:
  uvc_streaming_control defaults() const;
  uvc_streaming_control negotiated(const uvc_streaming_control& asked) const;
  void on_setup(const usb_ctrlrequest& req);
  void on_data(const uvc_request_data& data);
  void respond(uvc_request_data& r) {
    if (xioctl(fd_, UVCIOC_SEND_RESPONSE, &r) < 0) say("UVCIOC_SEND_RESPONSE: %s", std::strerror(errno));
  }
  bool stream_on();
  void stream_off(const char* why);
  void queue_frame(unsigned index);
  bool handle_event();  // false: the node is gone

  int fd_;
  std::vector<FormatDesc> formats_;
  unsigned streaming_intf_, max_payload_;
  const Clip& clip_;
  std::string status_;
  uvc_streaming_control probe_{}, commit_{};
  unsigned pending_cs_ = 0, pending_entity_ = 0, pending_intf_ = 0;  // a SET_CUR's data stage
  std::int16_t brightness_ = 128;
  std::uint8_t ae_mode_ = 1;

  bool streaming_ = false;
  bool stalled_ = false;  // SIGUSR1: no frame until the host starts the stream again
  const FormatDesc* format_ = nullptr;
  const FrameDesc* frame_ = nullptr;
  double interval_s_ = 0;
  std::vector<std::pair<void*, size_t>> maps_;
  std::vector<unsigned> free_;  // dequeued buffers, ready to fill
  Clock::time_point next_due_, started_;
  size_t sent_ = 0, streams_ = 0;
};

uvc_streaming_control Gadget::defaults() const {
  uvc_streaming_control c{};
  c.bFormatIndex = 1;
  c.bFrameIndex = 1;
  return negotiated(c);
}

// The host's PROBE with what the camera can do filled in: a known format and frame (else
// the first), the listed interval nearest the one asked for (else the frame's default).
uvc_streaming_control Gadget::negotiated(const uvc_streaming_control& asked) const {
  const FormatDesc* f = &formats_.front();
  for (const auto& g : formats_)
    if (g.index == asked.bFormatIndex) f = &g;
  const FrameDesc* fr = f->frame(asked.bFrameIndex);
  if (!fr) fr = &f->frames.front();
  unsigned interval = fr->default_interval;
  if (asked.dwFrameInterval) {
    interval = fr->intervals.front();
    for (unsigned v : fr->intervals)
      if (std::abs(long(v) - long(asked.dwFrameInterval)) <
          std::abs(long(interval) - long(asked.dwFrameInterval)))
        interval = v;
  }
  uvc_streaming_control c{};
  c.bmHint = 1;  // dwFrameInterval fixed
  c.bFormatIndex = f->index;
  c.bFrameIndex = fr->index;
  c.dwFrameInterval = interval;
  c.dwMaxVideoFrameSize = f->mjpeg ? fr->max_size : fr->width * fr->height * 2;
  c.dwMaxPayloadTransferSize = max_payload_;
  c.bmFramingInfo = 3;
  c.bPreferedVersion = 1;
  c.bMinVersion = 1;
  c.bMaxVersion = 1;
  return c;
}

void Gadget::on_setup(const usb_ctrlrequest& req) {
  uvc_request_data r{};
  const unsigned cs = req.wValue >> 8, intf = req.wIndex & 0xff, entity = req.wIndex >> 8;
  const unsigned len = std::min<unsigned>(req.wLength, sizeof r.data);
  if ((req.bRequestType & USB_TYPE_MASK) != USB_TYPE_CLASS) {
    r.length = -EL2HLT;  // a stall
    respond(r);
    return;
  }
  const auto put = [&](const void* p, unsigned n) {
    std::memcpy(r.data, p, std::min(n, len));
    r.length = std::min(n, len);
  };
  if (req.bRequest == UVC_SET_CUR) {  // the value follows in UVC_EVENT_DATA
    pending_cs_ = cs;
    pending_entity_ = entity;
    pending_intf_ = intf;
    r.length = len;
    respond(r);
    return;
  }
  if (intf == streaming_intf_ && (cs == UVC_VS_PROBE_CONTROL || cs == UVC_VS_COMMIT_CONTROL)) {
    uvc_streaming_control c{};
    switch (req.bRequest) {
      case UVC_GET_CUR: c = cs == UVC_VS_PROBE_CONTROL ? probe_ : commit_; break;
      case UVC_GET_MIN:
      case UVC_GET_DEF: c = defaults(); break;
      case UVC_GET_MAX: {
        uvc_streaming_control last{};
        last.bFormatIndex = formats_.back().index;
        last.bFrameIndex = formats_.back().frames.back().index;
        c = negotiated(last);
        break;
      }
      case UVC_GET_RES: break;  // all zero
      case UVC_GET_INFO: r.data[0] = UVC_CONTROL_CAP_GET | UVC_CONTROL_CAP_SET; r.length = 1; respond(r); return;
      case UVC_GET_LEN: r.data[0] = sizeof c; r.data[1] = 0; r.length = 2; respond(r); return;
      default: r.length = -EL2HLT; respond(r); return;
    }
    put(&c, sizeof c);
    respond(r);
    return;
  }
  // the control interface: camera terminal 1 (auto-exposure mode, 1 byte), processing
  // unit 2 (brightness, 2 bytes); anything else stalls
  const bool ae = entity == 1 && cs == UVC_CT_AE_MODE_CONTROL;
  const bool bright = entity == 2 && cs == UVC_PU_BRIGHTNESS_CONTROL;
  if (!ae && !bright) {
    r.length = -EL2HLT;
    respond(r);
    return;
  }
  const unsigned size = ae ? 1 : 2;
  std::int16_t v = 0;
  switch (req.bRequest) {
    case UVC_GET_CUR: v = ae ? ae_mode_ : brightness_; break;
    case UVC_GET_DEF: v = ae ? 1 : 128; break;
    case UVC_GET_MIN: v = ae ? 1 : 0; break;
    case UVC_GET_MAX: v = ae ? 1 : 255; break;
    case UVC_GET_RES: v = 1; break;  // AE: manual mode only
    case UVC_GET_INFO: r.data[0] = UVC_CONTROL_CAP_GET | UVC_CONTROL_CAP_SET; r.length = 1; respond(r); return;
    case UVC_GET_LEN: r.data[0] = size; r.data[1] = 0; r.length = 2; respond(r); return;
    default: r.length = -EL2HLT; respond(r); return;
  }
  put(&v, size);  // little endian
  respond(r);
}

void Gadget::on_data(const uvc_request_data& data) {
  if (data.length < 0) return;
  if (pending_intf_ == streaming_intf_ &&
      (pending_cs_ == UVC_VS_PROBE_CONTROL || pending_cs_ == UVC_VS_COMMIT_CONTROL)) {
    uvc_streaming_control asked{};
    std::memcpy(&asked, data.data, std::min<size_t>(data.length, sizeof asked));
    const uvc_streaming_control c = negotiated(asked);
    if (pending_cs_ == UVC_VS_PROBE_CONTROL) {
      probe_ = c;
    } else {
      commit_ = c;
      say("commit: format %u frame %u interval %u", c.bFormatIndex, c.bFrameIndex, c.dwFrameInterval);
    }
    return;
  }
  if (pending_entity_ == 2 && pending_cs_ == UVC_PU_BRIGHTNESS_CONTROL && data.length >= 2)
    std::memcpy(&brightness_, data.data, 2);
  else if (pending_entity_ == 1 && pending_cs_ == UVC_CT_AE_MODE_CONTROL && data.length >= 1)
    ae_mode_ = data.data[0];
}

bool Gadget::stream_on() {
  format_ = &formats_.front();
  for (const auto& f : formats_)
    if (f.index == commit_.bFormatIndex) format_ = &f;
  frame_ = format_->frame(commit_.bFrameIndex);
  if (!frame_) frame_ = &format_->frames.front();
  const unsigned w = frame_->width, h = frame_->height;
  if (format_->mjpeg && !clip_.jpegs.count({w, h})) {
    say("stream on: no MJPEG frames for %ux%u (--mjpeg %ux%u FILE)", w, h, w, h);
    return false;
  }
  v4l2_format fmt{};
  fmt.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
  fmt.fmt.pix.width = w;
  fmt.fmt.pix.height = h;
  fmt.fmt.pix.pixelformat = format_->mjpeg ? V4L2_PIX_FMT_MJPEG : V4L2_PIX_FMT_YUYV;
  fmt.fmt.pix.field = V4L2_FIELD_NONE;
  fmt.fmt.pix.sizeimage = commit_.dwMaxVideoFrameSize;
  if (xioctl(fd_, VIDIOC_S_FMT, &fmt) < 0) {
    say("VIDIOC_S_FMT: %s", std::strerror(errno));
    return false;
  }
  v4l2_requestbuffers rb{};
  rb.count = kBuffers;
  rb.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
  rb.memory = V4L2_MEMORY_MMAP;
  if (xioctl(fd_, VIDIOC_REQBUFS, &rb) < 0 || rb.count < 2) {
    say("VIDIOC_REQBUFS: %s", std::strerror(errno));
    return false;
  }
  streaming_ = true;  // from here stream_off() undoes what is done
  stalled_ = false;
  g_stall = 0;
  for (unsigned i = 0; i < rb.count; ++i) {
    v4l2_buffer b{};
    b.type = rb.type;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = i;
    if (xioctl(fd_, VIDIOC_QUERYBUF, &b) < 0) {
      say("VIDIOC_QUERYBUF: %s", std::strerror(errno));
      return false;
    }
    void* p = mmap(nullptr, b.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_, b.m.offset);
    if (p == MAP_FAILED) {
      say("mmap: %s", std::strerror(errno));
      return false;
    }
    maps_.emplace_back(p, b.length);
    free_.push_back(i);
  }
  interval_s_ = commit_.dwFrameInterval * 1e-7;
  sent_ = 0;
  started_ = next_due_ = Clock::now();
  queue_frame(free_.back());  // one frame queued before STREAMON, the rest on time
  free_.pop_back();
  int type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
  if (xioctl(fd_, VIDIOC_STREAMON, &type) < 0) {
    say("VIDIOC_STREAMON: %s", std::strerror(errno));
    return false;
  }
  ++streams_;
  say("stream on: %s %ux%u at %.2f fps", format_->mjpeg ? "MJPEG" : "YUYV", w, h, 1 / interval_s_);
  return true;
}

void Gadget::queue_frame(unsigned index) {
  const unsigned w = frame_->width, h = frame_->height;
  auto& [p, len] = maps_[index];
  v4l2_buffer b{};
  b.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
  b.memory = V4L2_MEMORY_MMAP;
  b.index = index;
  if (format_->mjpeg) {
    const auto& frames = clip_.jpegs.at({w, h});
    const auto& j = frames[sent_ % frames.size()];
    b.bytesused = std::min(j.size(), len);
    std::memcpy(p, j.data(), b.bytesused);
  } else {
    b.bytesused = std::min<size_t>(size_t(w) * h * 2, len);
    fill_yuyv(clip_, sent_, w, h, static_cast<unsigned char*>(p));
  }
  if (xioctl(fd_, VIDIOC_QBUF, &b) < 0) {
    say("VIDIOC_QBUF: %s", std::strerror(errno));
    return;
  }
  ++sent_;
  next_due_ += std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(interval_s_));
  // behind by more than a frame (the emulated CPU was busy): no burst to catch up
  if (Clock::now() - next_due_ > std::chrono::duration<double>(interval_s_)) next_due_ = Clock::now();
}

void Gadget::stream_off(const char* why) {
  if (!streaming_) return;
  int type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
  xioctl(fd_, VIDIOC_STREAMOFF, &type);
  for (auto& [p, len] : maps_) munmap(p, len);
  maps_.clear();
  free_.clear();
  v4l2_requestbuffers rb{};
  rb.type = type;
  rb.memory = V4L2_MEMORY_MMAP;
  xioctl(fd_, VIDIOC_REQBUFS, &rb);
  streaming_ = false;
  const double s = std::chrono::duration<double>(Clock::now() - started_).count();
  const double fps = s > 0 ? sent_ / s : 0;
  say("stream off (%s): %zu frames in %.1f s, %.2f fps (interval %.2f fps)", why, sent_, s, fps,
      1 / interval_s_);
  if (!status_.empty()) {
    const std::string tmp = status_ + ".tmp";
    if (FILE* f = std::fopen(tmp.c_str(), "w")) {
      std::fprintf(f, "streams=%zu last=%s %ux%u frames=%zu seconds=%.2f fps=%.2f interval_fps=%.2f\n",
                   streams_, format_->mjpeg ? "MJPEG" : "YUYV", frame_->width, frame_->height,
                   sent_, s, fps, 1 / interval_s_);
      std::fclose(f);
      std::rename(tmp.c_str(), status_.c_str());
    }
  }
}

bool Gadget::handle_event() {
  v4l2_event ev{};
  if (xioctl(fd_, VIDIOC_DQEVENT, &ev) < 0) {
    if (errno == ENODEV) return false;
    if (errno != ENOENT && errno != EAGAIN) say("VIDIOC_DQEVENT: %s", std::strerror(errno));
    return true;
  }
  uvc_event u;
  std::memcpy(&u, ev.u.data, sizeof u);
  switch (ev.type) {
    case UVC_EVENT_CONNECT: say("connect"); break;
    case UVC_EVENT_DISCONNECT: say("disconnect"); stream_off("disconnect"); break;
    case UVC_EVENT_SETUP: on_setup(u.req); break;
    case UVC_EVENT_DATA: on_data(u.data); break;
    case UVC_EVENT_STREAMON:
      if (!stream_on()) stream_off("failed start");
      break;
    case UVC_EVENT_STREAMOFF: stream_off("host"); break;
  }
  return true;
}

int Gadget::run() {
  for (unsigned t = UVC_EVENT_FIRST; t <= UVC_EVENT_LAST; ++t) {
    v4l2_event_subscription s{};
    s.type = t;
    // subscribing to SETUP connects the function to the bus (the host then enumerates)
    if (xioctl(fd_, VIDIOC_SUBSCRIBE_EVENT, &s) < 0) {
      say("VIDIOC_SUBSCRIBE_EVENT %u: %s", t, std::strerror(errno));
      return 1;
    }
  }
  while (!g_stop) {
    int timeout_ms = 1000;
    if (g_stall && streaming_ && !stalled_) {
      stalled_ = true;
      say("stalled: no frame until the host starts the stream again");
    }
    if (streaming_ && !stalled_ && !free_.empty()) {
      const auto wait = std::chrono::duration_cast<std::chrono::milliseconds>(next_due_ - Clock::now());
      timeout_ms = int(std::clamp<long long>(wait.count(), 0, 1000));
    }
    pollfd p{fd_, short(POLLPRI | (streaming_ ? POLLOUT : 0)), 0};
    const int r = poll(&p, 1, timeout_ms);
    if (r < 0 && errno == EINTR) continue;
    if (r < 0) {
      say("poll: %s", std::strerror(errno));
      break;
    }
    if (p.revents & POLLPRI) {
      if (!handle_event()) {
        say("the gadget's node is gone (unbound from the UDC): closing it");
        break;
      }
    } else if (p.revents & (POLLERR | POLLHUP)) {
      // no event: either the node is gone or the queue is not streaming
      v4l2_capability cap{};
      if (xioctl(fd_, VIDIOC_QUERYCAP, &cap) < 0 && errno == ENODEV) {
        say("the gadget's node is gone (unbound from the UDC): closing it");
        break;
      }
      if (!streaming_ || stalled_) std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    if (streaming_ && (p.revents & POLLOUT)) {
      v4l2_buffer b{};
      b.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
      b.memory = V4L2_MEMORY_MMAP;
      while (xioctl(fd_, VIDIOC_DQBUF, &b) == 0) free_.push_back(b.index);
    }
    if (streaming_ && !stalled_ && !free_.empty() && Clock::now() >= next_due_) {
      queue_frame(free_.back());
      free_.pop_back();
    }
  }
  stream_off(g_stop ? "signal" : "unplugged");
  return 0;
}

std::optional<std::string> node_named(const std::string& name) {
  for (const auto& e : fs::directory_iterator("/sys/class/video4linux")) {
    std::string n = read_text(e.path() / "name");
    while (!n.empty() && n.back() == '\n') n.pop_back();
    if (n == name) return "/dev/" + e.path().filename().string();
  }
  return std::nullopt;
}

int usage() {
  std::fprintf(stderr, "usage: uvc_gadget --function DIR [--node DEV] --yuyv WxH FILE "
                       "[--mjpeg WxH FILE]... [--status FILE]\n");
  return 2;
}

bool parse_size(const char* s, unsigned& w, unsigned& h) {
  return std::sscanf(s, "%ux%u", &w, &h) == 2 && w > 0 && h > 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::string function, node, status;
  Clip clip;
  for (int a = 1; a < argc; ++a) {
    const std::string opt = argv[a];
    if (opt == "--function" && a + 1 < argc) {
      function = argv[++a];
    } else if (opt == "--node" && a + 1 < argc) {
      node = argv[++a];
    } else if (opt == "--status" && a + 1 < argc) {
      status = argv[++a];
    } else if (opt == "--yuyv" && a + 2 < argc) {
      if (!parse_size(argv[++a], clip.yuyv_w, clip.yuyv_h)) return usage();
      clip.yuyv = map_file(argv[++a]);
      clip.yuyv_frames = clip.yuyv.size() / (size_t(clip.yuyv_w) * clip.yuyv_h * 2);
    } else if (opt == "--mjpeg" && a + 2 < argc) {
      unsigned w, h;
      if (!parse_size(argv[++a], w, h)) return usage();
      clip.jpegs[{w, h}] = split_jpegs(map_file(argv[++a]));
      if (clip.jpegs[{w, h}].empty()) {
        say("%s holds no JPEG frame", argv[a]);
        return 2;
      }
    } else {
      return usage();
    }
  }
  if (function.empty() || !clip.yuyv_frames) return usage();
  auto formats = read_formats(function);
  if (formats.empty() || std::any_of(formats.begin(), formats.end(),
                                     [](const auto& f) { return f.frames.empty(); })) {
    say("%s/streaming/header/h links no format with frames", function.c_str());
    return 2;
  }
  for (const auto& f : formats)
    for (const auto& fr : f.frames) {
      std::string list;
      for (unsigned v : fr.intervals) list += " " + std::to_string(v);
      say("format %u %s frame %u: %ux%u, intervals%s", f.index, f.mjpeg ? "MJPEG" : "YUYV",
          fr.index, fr.width, fr.height, list.c_str());
    }
  if (node.empty()) {
    // f_uvc names its node after the gadget (the UDC driver): "dummy_udc" here
    const auto n = node_named("dummy_udc");
    if (!n) {
      say("no video node named dummy_udc: is the gadget bound to the UDC?");
      return 1;
    }
    node = *n;
  }
  const int fd = open(node.c_str(), O_RDWR | O_NONBLOCK);
  if (fd < 0) {
    say("open %s: %s", node.c_str(), std::strerror(errno));
    return 1;
  }
  std::signal(SIGTERM, on_signal);
  std::signal(SIGINT, on_signal);
  std::signal(SIGUSR1, on_stall);
  Gadget gadget(fd, std::move(formats), read_uint(fs::path(function) / "streaming/bInterfaceNumber"),
                read_uint(fs::path(function) / "streaming_maxpacket"), clip, status);
  say("%s: serving", node.c_str());
  const int rc = gadget.run();
  close(fd);
  return rc;
}
