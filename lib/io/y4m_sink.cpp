#include "io/y4m_sink.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <sys/uio.h>

#include <csignal>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "io/fd.hpp"

namespace guise::io {
namespace {

/// Writes all of \p iov, completing partial writes; false with errno set on error.
bool write_all(int fd, iovec* iov, int count) {
  while (count > 0) {
    const ssize_t n = ::writev(fd, iov, count);
    if (n < 0) {
      if (errno == EINTR) continue;
      return false;
    }
    std::size_t left = static_cast<std::size_t>(n);
    while (count > 0 && left >= iov->iov_len) {
      left -= iov->iov_len;
      ++iov;
      --count;
    }
    if (count > 0) {
      iov->iov_base = static_cast<char*>(iov->iov_base) + left;
      iov->iov_len -= left;
    }
  }
  return true;
}

class Y4mSink final : public Sink {
 public:
  Y4mSink(std::string path, bool fifo, UniqueFd fd, const OutputFormat& format)
      : path_(std::move(path)),
        fifo_(fifo),
        fd_(std::move(fd)),
        header_(fmt::format("YUV4MPEG2 W{} H{} F{}:1 Ip A1:1 C420jpeg\n", format.width,
                            format.height, format.fps)),
        frame_(frame_bytes(PixelFormat::kI420, format.width, format.height)) {}

  ~Y4mSink() override {
    if (fifo_ || !fd_) return;
    // Regular file: publish it whole, or not at all.
    const bool synced = ::fsync(fd_.get()) == 0;
    fd_.reset();
    std::error_code ec;
    if (synced && !failed_) {
      std::filesystem::rename(partial(), path_, ec);
      if (ec) spdlog::error("y4m:{}: cannot rename {}: {}", path_, partial(), ec.message());
    } else {
      spdlog::error("y4m:{}: output incomplete, removing {}", path_, partial());
      std::filesystem::remove(partial(), ec);
    }
  }

  Result<void> write(const RenderedFrame& frame) override {
    if (failed_) return make_error(Errc::kIo, fmt::format("y4m:{}: an earlier write failed", path_));
    if (fifo_ && !fd_ && !open_fifo()) return {};  // no reader yet: drop the frame
    bgr_to_i420(frame.pixels(), frame_);
    static constexpr char kFrameTag[] = "FRAME\n";
    iovec iov[3];
    int n = 0;
    if (!header_sent_) iov[n++] = {header_.data(), header_.size()};
    iov[n++] = {const_cast<char*>(kFrameTag), sizeof(kFrameTag) - 1};
    iov[n++] = {frame_.data(), frame_.size()};
    if (!write_all(fd_.get(), iov, n)) {
      const int err = errno;
      if (fifo_ && err == EPIPE) {  // the reader went away: wait for the next one
        spdlog::info("y4m:{}: reader closed the fifo; waiting for a new one", path_);
        fd_.reset();
        header_sent_ = false;
        return {};
      }
      failed_ = true;
      return make_error(Errc::kIo, fmt::format("y4m:{}: write failed: {}", fifo_ ? path_ : partial(),
                                               std::strerror(err)));
    }
    header_sent_ = true;
    return {};
  }

  std::string description() const override { return "y4m:" + path_; }

 private:
  std::string partial() const { return path_ + ".partial"; }
  bool open_fifo() {
    const int fd = ::open(path_.c_str(), O_WRONLY | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) return false;  // ENXIO: no reader yet
    // Blocking writes from here on: a slow reader slows only the output thread's write,
    // which is bounded by the fifo buffer; the daemon counts it as a late tick.
    ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) & ~O_NONBLOCK);
    fd_.reset(fd);
    spdlog::info("y4m:{}: reader connected", path_);
    return true;
  }

  std::string path_;
  bool fifo_;
  UniqueFd fd_;
  std::string header_;
  std::vector<std::uint8_t> frame_;
  bool header_sent_ = false;
  bool failed_ = false;
};

}  // namespace

Result<std::unique_ptr<Sink>> open_y4m_sink(const Spec& spec, const OutputFormat& format) {
  const std::string& path = spec.target;
  if (path.empty()) return make_error(Errc::kInvalidArgument, "y4m sink needs a path: y4m:PATH");
  if (format.width % 2 || format.height % 2) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("y4m:{}: 4:2:0 output needs an even size, not {}x{}", path,
                                  format.width, format.height));
  }
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0 && S_ISFIFO(st.st_mode)) {
    ::signal(SIGPIPE, SIG_IGN);  // EPIPE is handled per write
    return std::unique_ptr<Sink>(std::make_unique<Y4mSink>(path, true, UniqueFd(), format));
  }
  const std::string partial = path + ".partial";
  UniqueFd fd(::open(partial.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644));
  if (!fd) {
    return make_error(Errc::kIo, fmt::format("y4m:{}: cannot create the output file: {}; choose a "
                                             "writable path", path, std::strerror(errno)));
  }
  return std::unique_ptr<Sink>(std::make_unique<Y4mSink>(path, false, std::move(fd), format));
}

}  // namespace guise::io
