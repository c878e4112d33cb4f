// vmtool: the VM test's own small V4L2 programs and frame statistics (tests/e2e/vm).
// Built on the host by ./run, run in the guest. Under emulation (TCG) every process
// start of ffmpeg costs ~10 s of dynamic linking; this links libstdc++ only, so the
// repeated roles (camera producer, fault-time consumers, waiting for a device) start
// at once and leave the emulated CPUs to the daemon.
//
//   vmtool caps DEV [WAIT_S]        card and device caps; with WAIT_S, waits until the
//                                   device offers Video Capture (exit 1 if it never does)
//   vmtool camera [--retry S] [--ready FILE] DEV yuyv W H FPS FILE
//   vmtool camera [--retry S] [--ready FILE] DEV mjpeg W H FPS JPEG...
//                                   writes FILE's W*H*2-byte frames, looped, or the JPEG
//                                   files, at FPS, until SIGTERM; what a camera driver
//                                   does for its reader, with write() I/O. Exit 3 when
//                                   the device holds another format; with --retry, asks
//                                   again (closing the device in between) for S seconds
//                                   first. --ready: FILE gets "WxH FOURCC" once streaming
//   vmtool grab DEV N PREFIX        mmap-streams N frames (or until SIGTERM) of a YUYV
//                                   device; writes PREFIX.times ("unix_time bytes" per
//                                   frame, flushed each frame), PREFIX.small (the Y plane
//                                   squeezed to 64x48) and PREFIX.crop (its centre 4:3
//                                   crop at 64x48); prints the format
//   vmtool ncc W H TEST REF [STEP]  per TEST frame the best normalised cross-correlation
//                                   with any REF frame: frames, max, mean; with STEP, every
//                                   STEP-th TEST frame only (long recordings under TCG)
//   vmtool motion W H TEST          mean absolute difference of consecutive frames:
//                                   frames, distinct, max_mad, mean_mad
// Frames for ncc/motion are raw 8-bit grey (ffmpeg -pix_fmt gray -f rawvideo).
#include <fcntl.h>
#include <linux/videodev2.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <string>
#include <thread>
#include <vector>

namespace {

constexpr int kSmallW = 64, kSmallH = 48;
volatile std::sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

int fail(const char* what, const std::string& where) {
  std::fprintf(stderr, "vmtool: %s: %s: %s\n", where.c_str(), what, std::strerror(errno));
  return 2;
}

int xioctl(int fd, unsigned long req, void* arg) {
  int r;
  do r = ioctl(fd, req, arg);
  while (r < 0 && errno == EINTR);
  return r;
}

double unix_time() {
  using namespace std::chrono;
  return duration<double>(system_clock::now().time_since_epoch()).count();
}

std::string fourcc(unsigned f) {
  return {char(f & 0xff), char((f >> 8) & 0xff), char((f >> 16) & 0xff), char(f >> 24)};
}

std::vector<unsigned char> slurp(const char* path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    std::fprintf(stderr, "vmtool: cannot open %s\n", path);
    std::exit(2);
  }
  return {std::istreambuf_iterator<char>(in), {}};
}

// --- caps -----------------------------------------------------------------------------
int caps(const char* dev, double wait_s) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(wait_s);
  for (;;) {
    int fd = open(dev, O_RDWR | O_NONBLOCK);
    if (fd < 0) return fail("open", dev);
    v4l2_capability cap{};
    const int r = xioctl(fd, VIDIOC_QUERYCAP, &cap);
    close(fd);
    if (r < 0) return fail("VIDIOC_QUERYCAP", dev);
    const bool capture = cap.device_caps & V4L2_CAP_VIDEO_CAPTURE;
    if (capture || wait_s <= 0 || std::chrono::steady_clock::now() > end) {
      std::printf("card=%s capture=%d output=%d\n", reinterpret_cast<char*>(cap.card), capture,
                  bool(cap.device_caps & V4L2_CAP_VIDEO_OUTPUT));
      return capture || wait_s <= 0 ? 0 : 1;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
}

// --- camera: a producer writing frames to a v4l2loopback device -------------------------
// Opens DEV and sets the output format. v4l2loopback 0.12 answers S_FMT with the format it
// already has while anyone holds the device open, the asker included: so a producer that
// waits for a reader to let go must close the device between tries, or it holds the old
// format itself. Returns the fd, -3 while the format is held, -2 on other errors.
int open_producer(const char* dev, unsigned w, unsigned h, unsigned want, bool quiet) {
  int fd = open(dev, O_RDWR);
  if (fd < 0) {
    fail("open", dev);
    return -2;
  }
  v4l2_format fmt{};
  fmt.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
  fmt.fmt.pix.width = w;
  fmt.fmt.pix.height = h;
  fmt.fmt.pix.pixelformat = want;
  fmt.fmt.pix.field = V4L2_FIELD_NONE;
  fmt.fmt.pix.bytesperline = want == V4L2_PIX_FMT_YUYV ? w * 2 : 0;
  fmt.fmt.pix.sizeimage = w * h * 2;
  fmt.fmt.pix.colorspace = V4L2_COLORSPACE_SRGB;
  if (xioctl(fd, VIDIOC_S_FMT, &fmt) < 0) {
    fail("VIDIOC_S_FMT", dev);
    close(fd);
    return -2;
  }
  if (fmt.fmt.pix.width == w && fmt.fmt.pix.height == h && fmt.fmt.pix.pixelformat == want)
    return fd;
  if (!quiet)
    std::fprintf(stderr, "vmtool: camera: %s keeps %ux%u %s (asked %ux%u %s): the format is "
                 "held by another opener\n", dev, fmt.fmt.pix.width, fmt.fmt.pix.height,
                 fourcc(fmt.fmt.pix.pixelformat).c_str(), w, h, fourcc(want).c_str());
  close(fd);
  return -3;
}

int camera(const char* dev, const std::string& kind, unsigned w, unsigned h, double fps,
           char** files, int nfiles, double retry_s, const char* ready) {
  std::vector<std::vector<unsigned char>> frames;
  if (kind == "yuyv") {
    const auto all = slurp(files[0]);
    const size_t size = size_t(w) * h * 2;
    for (size_t off = 0; off + size <= all.size(); off += size)
      frames.emplace_back(all.begin() + off, all.begin() + off + size);
  } else {
    for (int i = 0; i < nfiles; ++i) frames.push_back(slurp(files[i]));
  }
  if (frames.empty()) {
    std::fprintf(stderr, "vmtool: camera: no frames\n");
    return 2;
  }
  std::signal(SIGTERM, on_signal);
  std::signal(SIGINT, on_signal);
  const unsigned want = kind == "yuyv" ? V4L2_PIX_FMT_YUYV : V4L2_PIX_FMT_MJPEG;
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::duration<double>(retry_s);
  int fd, tries = 0;
  for (;;) {
    const bool last = std::chrono::steady_clock::now() >= give_up;
    fd = open_producer(dev, w, h, want, !last);
    ++tries;
    if (fd >= 0) break;
    if (fd == -2) return 2;
    if (last || g_stop) return 3;
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  if (tries > 1)
    std::fprintf(stderr, "vmtool: camera: %s set to %ux%u %s at try %d (the format was held "
                 "by another opener before)\n", dev, w, h, fourcc(want).c_str(), tries);
  // v4l2loopback 0.12 counts an opener as the producer only after STREAMON: a producer
  // that just write()s leaves the device capture-only when it exits while a reader (the
  // daemon) holds it, and no producer can open it again (ffmpeg's v4l2 output does that)
  v4l2_buf_type type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
  if (xioctl(fd, VIDIOC_STREAMON, &type) < 0) return fail("VIDIOC_STREAMON", dev);
  if (ready) {
    // written whole under another name and renamed: a reader never sees half a line
    const std::string tmp = std::string(ready) + ".tmp";
    if (FILE* f = std::fopen(tmp.c_str(), "w")) {
      std::fprintf(f, "%ux%u %s\n", w, h, fourcc(want).c_str());
      std::fclose(f);
      std::rename(tmp.c_str(), ready);
    }
  }
  const auto period = std::chrono::duration<double>(1.0 / fps);
  auto next = std::chrono::steady_clock::now();
  for (size_t i = 0; !g_stop; ++i) {
    const auto& f = frames[i % frames.size()];
    if (write(fd, f.data(), f.size()) < 0 && errno != EINTR) return fail("write", dev);
    next += std::chrono::duration_cast<std::chrono::steady_clock::duration>(period);
    std::this_thread::sleep_until(next);
  }
  xioctl(fd, VIDIOC_STREAMOFF, &type);
  close(fd);
  return 0;
}

// --- grab: a consumer, as a video-call application reads a camera ----------------------
// Box-averaged Y of the region (x0,y0,rw,rh) of a YUYV frame into a kSmallW x kSmallH grey
// frame, as ffmpeg's scaler gives for the reference frames (close enough for an NCC).
void thumbnail(const unsigned char* yuyv, unsigned stride, unsigned x0, unsigned y0,
               unsigned rw, unsigned rh, unsigned char* out) {
  for (int ty = 0; ty < kSmallH; ++ty)
    for (int tx = 0; tx < kSmallW; ++tx) {
      const unsigned xa = x0 + tx * rw / kSmallW, xb = x0 + (tx + 1) * rw / kSmallW;
      const unsigned ya = y0 + ty * rh / kSmallH, yb = y0 + (ty + 1) * rh / kSmallH;
      unsigned sum = 0, n = 0;
      for (unsigned y = ya; y < yb; ++y)
        for (unsigned x = xa; x < xb; ++x, ++n) sum += yuyv[y * stride + 2 * x];
      out[ty * kSmallW + tx] = n ? sum / n : 0;
    }
}

int grab(const char* dev, long n, const std::string& prefix) {
  int fd = open(dev, O_RDWR);
  if (fd < 0) return fail("open", dev);
  v4l2_format fmt{};
  fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (xioctl(fd, VIDIOC_G_FMT, &fmt) < 0) return fail("VIDIOC_G_FMT", dev);
  const v4l2_pix_format pix = fmt.fmt.pix;
  std::printf("format=%s width=%u height=%u sizeimage=%u\n", fourcc(pix.pixelformat).c_str(),
              pix.width, pix.height, pix.sizeimage);
  std::fflush(stdout);
  const bool yuyv = pix.pixelformat == V4L2_PIX_FMT_YUYV;

  v4l2_requestbuffers req{};
  req.count = 4;
  req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  req.memory = V4L2_MEMORY_MMAP;
  if (xioctl(fd, VIDIOC_REQBUFS, &req) < 0) return fail("VIDIOC_REQBUFS", dev);
  std::vector<std::pair<void*, size_t>> maps;
  for (unsigned i = 0; i < req.count; ++i) {
    v4l2_buffer b{};
    b.type = req.type;
    b.memory = req.memory;
    b.index = i;
    if (xioctl(fd, VIDIOC_QUERYBUF, &b) < 0) return fail("VIDIOC_QUERYBUF", dev);
    void* p = mmap(nullptr, b.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd, b.m.offset);
    if (p == MAP_FAILED) return fail("mmap", dev);
    maps.emplace_back(p, b.length);
    if (xioctl(fd, VIDIOC_QBUF, &b) < 0) return fail("VIDIOC_QBUF", dev);
  }
  v4l2_buf_type type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (xioctl(fd, VIDIOC_STREAMON, &type) < 0) return fail("VIDIOC_STREAMON", dev);

  std::signal(SIGTERM, on_signal);
  std::signal(SIGINT, on_signal);
  FILE* times = std::fopen((prefix + ".times").c_str(), "w");
  FILE* small = std::fopen((prefix + ".small").c_str(), "wb");
  FILE* crop = std::fopen((prefix + ".crop").c_str(), "wb");
  if (!times || !small || !crop) return fail("fopen", prefix);
  std::vector<unsigned char> thumb(kSmallW * kSmallH);
  long got = 0;
  while (!g_stop && got < n) {
    pollfd p{fd, POLLIN, 0};
    const int r = poll(&p, 1, 500);
    if (r < 0 && errno == EINTR) continue;
    if (r < 0) return fail("poll", dev);
    if (r == 0) continue;  // a stalled producer: keep waiting, the shell judges the gap
    v4l2_buffer b{};
    b.type = type;
    b.memory = V4L2_MEMORY_MMAP;
    if (xioctl(fd, VIDIOC_DQBUF, &b) < 0) {
      if (errno == EAGAIN) continue;
      return fail("VIDIOC_DQBUF", dev);
    }
    std::fprintf(times, "%.6f %u\n", unix_time(), b.bytesused);
    std::fflush(times);
    if (yuyv && b.bytesused >= pix.width * pix.height * 2) {
      const auto* data = static_cast<const unsigned char*>(maps[b.index].first);
      thumbnail(data, pix.bytesperline, 0, 0, pix.width, pix.height, thumb.data());
      std::fwrite(thumb.data(), 1, thumb.size(), small);
      const unsigned cw = std::min(pix.width, pix.height * 4 / 3);
      thumbnail(data, pix.bytesperline, (pix.width - cw) / 2, 0, cw, pix.height, thumb.data());
      std::fwrite(thumb.data(), 1, thumb.size(), crop);
    }
    ++got;
    if (xioctl(fd, VIDIOC_QBUF, &b) < 0) return fail("VIDIOC_QBUF", dev);
  }
  xioctl(fd, VIDIOC_STREAMOFF, &type);
  std::fclose(times);
  std::fclose(small);
  std::fclose(crop);
  for (auto& [p, len] : maps) munmap(p, len);
  close(fd);
  std::printf("frames=%ld\n", got);
  return 0;
}

// --- statistics -------------------------------------------------------------------------
using Frame = std::vector<unsigned char>;

std::vector<Frame> read_frames(const char* path, size_t frame_size) {
  const auto all = slurp(path);
  std::vector<Frame> frames;
  for (size_t off = 0; off + frame_size <= all.size(); off += frame_size)
    frames.emplace_back(all.begin() + off, all.begin() + off + frame_size);
  if (frames.empty()) {
    std::fprintf(stderr, "vmtool: %s holds no complete %zu-byte frame\n", path, frame_size);
    std::exit(2);
  }
  return frames;
}

// Zero-mean, unit-norm copy, so that the NCC of two frames is their dot product. A flat
// frame has no structure to correlate: it stays all zeros (NCC 0 with anything).
std::vector<double> normalised(const Frame& f) {
  double mean = 0;
  for (unsigned char v : f) mean += v;
  mean /= f.size();
  std::vector<double> z(f.size());
  double norm = 0;
  for (size_t i = 0; i < f.size(); ++i) {
    z[i] = f[i] - mean;
    norm += z[i] * z[i];
  }
  norm = std::sqrt(norm);
  for (double& v : z) v = norm > 0 ? v / norm : 0;
  return z;
}

int ncc(const std::vector<Frame>& test, const std::vector<Frame>& ref) {
  std::vector<std::vector<double>> refs;
  for (const Frame& r : ref) refs.push_back(normalised(r));
  double best_max = -1, sum = 0;
  for (const Frame& t : test) {
    const std::vector<double> z = normalised(t);
    double best = -1;
    for (const auto& r : refs) {
      double dot = 0;
      for (size_t i = 0; i < z.size(); ++i) dot += z[i] * r[i];
      best = std::max(best, dot);
    }
    best_max = std::max(best_max, best);
    sum += best;
  }
  std::printf("frames=%zu max=%.3f mean=%.3f\n", test.size(), best_max, sum / test.size());
  return 0;
}

int motion(const std::vector<Frame>& test) {
  double max_mad = 0, sum = 0;
  size_t distinct = 1;
  for (size_t k = 1; k < test.size(); ++k) {
    double mad = 0;
    for (size_t i = 0; i < test[k].size(); ++i) mad += std::abs(test[k][i] - test[k - 1][i]);
    mad /= test[k].size();
    if (test[k] != test[k - 1]) ++distinct;
    max_mad = std::max(max_mad, mad);
    sum += mad;
  }
  const size_t pairs = test.size() > 1 ? test.size() - 1 : 1;
  std::printf("frames=%zu distinct=%zu max_mad=%.3f mean_mad=%.3f\n", test.size(), distinct,
              max_mad, sum / pairs);
  return 0;
}

int usage() {
  std::fprintf(stderr, "usage: vmtool caps DEV [WAIT_S] | camera [--retry S] [--ready FILE] DEV "
               "yuyv|mjpeg W H FPS FILE... |"
               " grab DEV N PREFIX | ncc W H TEST REF [STEP] | motion W H TEST\n");
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) return usage();
  const std::string cmd = argv[1];
  if (cmd == "caps") return caps(argv[2], argc > 3 ? std::atof(argv[3]) : 0);
  if (cmd == "camera") {
    double retry_s = 0;
    const char* ready = nullptr;
    int a = 2;
    for (; a + 1 < argc && std::strncmp(argv[a], "--", 2) == 0; a += 2) {
      if (std::strcmp(argv[a], "--retry") == 0) retry_s = std::atof(argv[a + 1]);
      else if (std::strcmp(argv[a], "--ready") == 0) ready = argv[a + 1];
      else return usage();
    }
    if (argc - a < 6) return usage();
    return camera(argv[a], argv[a + 1], std::atoi(argv[a + 2]), std::atoi(argv[a + 3]),
                  std::atof(argv[a + 4]), argv + a + 5, argc - a - 5, retry_s, ready);
  }
  if (cmd == "grab" && argc == 5) return grab(argv[2], std::atol(argv[3]), argv[4]);
  if ((cmd == "ncc" && (argc == 6 || argc == 7)) || (cmd == "motion" && argc == 5)) {
    const size_t size = std::strtoul(argv[2], nullptr, 10) * std::strtoul(argv[3], nullptr, 10);
    auto test = read_frames(argv[4], size);
    if (cmd == "ncc" && argc == 7) {
      const size_t step = std::max(1ul, std::strtoul(argv[6], nullptr, 10));
      std::vector<Frame> kept;
      for (size_t i = 0; i < test.size(); i += step) kept.push_back(std::move(test[i]));
      test = std::move(kept);
    }
    return cmd == "ncc" ? ncc(test, read_frames(argv[5], size)) : motion(test);
  }
  return usage();
}
