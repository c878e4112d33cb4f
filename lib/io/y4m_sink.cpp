#include "io/y4m_sink.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <sys/uio.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "io/fd.hpp"

namespace guise::io {
namespace {

namespace fs = std::filesystem;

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

/// How the sink reaches its target.
enum class Target {
  kFile,    ///< a regular file (or a new one): written to a temporary file, renamed at close
  kFifo,    ///< a fifo: opened when a reader comes, reopened after the reader leaves
  kStream,  ///< written as it comes: standard output or a character device (/dev/null)
};

class Y4mSink final : public Sink {
 public:
  Y4mSink(std::string path, Target target, UniqueFd fd, std::string temp, const OutputFormat& format)
      : path_(std::move(path)),
        target_(target),
        fd_(std::move(fd)),
        temp_(std::move(temp)),
        header_(fmt::format("YUV4MPEG2 W{} H{} F{}:1 Ip A1:1 C420jpeg\n", format.width,
                            format.height, format.fps)),
        frame_(frame_bytes(PixelFormat::kI420, format.width, format.height)) {}

  ~Y4mSink() override {
    if (auto r = close(); !r) spdlog::error("{}", r.error().message);
  }

  Result<void> close() override {
    if (closed_) return {};
    closed_ = true;
    if (target_ != Target::kFile) {
      fd_.reset();
      if (failed_) return make_error(Errc::kIo, fmt::format("y4m:{}: output incomplete", path_));
      return {};
    }
    // Regular file: publish it whole, or not at all.
    const bool synced = fd_ && ::fsync(fd_.get()) == 0;
    const int sync_err = errno;
    fd_.reset();
    std::error_code ec;
    if (synced && !failed_) {
      fs::rename(temp_, path_, ec);
      if (!ec) return {};
      fs::remove(temp_, ec);
      return make_error(Errc::kIo, fmt::format("y4m:{}: cannot publish the output ({}); nothing "
                                               "was written there",
                                               path_, ec.message()));
    }
    fs::remove(temp_, ec);
    return make_error(Errc::kIo,
                      fmt::format("y4m:{}: output incomplete ({}), not written; check the free "
                                  "space and the folder's permissions",
                                  path_, failed_ ? error_ : std::strerror(sync_err)));
  }

  Result<void> write(const RenderedFrame& frame) override {
    if (closed_) return make_error(Errc::kIo, fmt::format("y4m:{}: already closed", path_));
    if (failed_) return make_error(Errc::kIo, fmt::format("y4m:{}: an earlier write failed", path_));
    if (target_ == Target::kFifo && !fd_ && !open_fifo()) return {};  // no reader yet: drop
    bgr_to_i420(frame.pixels(), frame_);
    static constexpr char kFrameTag[] = "FRAME\n";
    iovec iov[3];
    int n = 0;
    if (!header_sent_) iov[n++] = {header_.data(), header_.size()};
    iov[n++] = {const_cast<char*>(kFrameTag), sizeof(kFrameTag) - 1};
    iov[n++] = {frame_.data(), frame_.size()};
    if (!write_all(fd_.get(), iov, n)) {
      const int err = errno;
      if (target_ == Target::kFifo && err == EPIPE) {  // the reader went away: wait for the next
        spdlog::info("y4m:{}: reader closed the fifo; waiting for a new one", path_);
        fd_.reset();
        header_sent_ = false;
        return {};
      }
      failed_ = true;
      error_ = std::strerror(err);
      return make_error(Errc::kIo, fmt::format("y4m:{}: write failed: {}", path_, error_));
    }
    header_sent_ = true;
    return {};
  }

  std::string description() const override { return "y4m:" + path_; }

 private:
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
  Target target_;
  UniqueFd fd_;
  std::string temp_;  // kFile: the temporary file renamed onto path_ at close()
  std::string header_;
  std::vector<std::uint8_t> frame_;
  std::string error_;
  bool header_sent_ = false;
  bool failed_ = false;
  bool closed_ = false;
};

const char* kind_of(mode_t mode) {
  if (S_ISDIR(mode)) return "a folder";
  if (S_ISBLK(mode)) return "a block device";
  if (S_ISSOCK(mode)) return "a socket";
  return "not a regular file";
}

}  // namespace

Result<std::unique_ptr<Sink>> open_y4m_sink(const Spec& spec, const OutputFormat& format) {
  const std::string& path = spec.target;
  if (path.empty()) {
    return make_error(Errc::kInvalidArgument, "y4m sink needs a path: y4m:PATH (or y4m:- for "
                                              "standard output)");
  }
  if (format.width % 2 || format.height % 2) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("y4m:{}: 4:2:0 output needs an even size, not {}x{}", path,
                                  format.width, format.height));
  }
  if (format.fps < 1 || format.fps > kMaxY4mFps) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("y4m:{}: frame rate {} is outside 1..{} fps", path, format.fps,
                                  kMaxY4mFps));
  }
  auto stream = [&](int fd, std::string name) -> Result<std::unique_ptr<Sink>> {
    ::signal(SIGPIPE, SIG_IGN);  // a reader that goes away is a write error, not a signal
    return std::unique_ptr<Sink>(
        std::make_unique<Y4mSink>(std::move(name), Target::kStream, UniqueFd(fd), "", format));
  };
  if (path == "-") {
    const int fd = ::fcntl(STDOUT_FILENO, F_DUPFD_CLOEXEC, 3);
    if (fd < 0) {
      return make_error(Errc::kIo, fmt::format("y4m:-: standard output is not open: {}",
                                               std::strerror(errno)));
    }
    return stream(fd, "-");
  }
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0) {
    if (S_ISFIFO(st.st_mode)) {
      ::signal(SIGPIPE, SIG_IGN);  // EPIPE is handled per write
      return std::unique_ptr<Sink>(
          std::make_unique<Y4mSink>(path, Target::kFifo, UniqueFd(), "", format));
    }
    if (S_ISCHR(st.st_mode)) {  // /dev/null, /dev/full, a terminal: written in place
      const int fd = ::open(path.c_str(), O_WRONLY | O_NOCTTY | O_CLOEXEC);
      if (fd < 0) {
        return make_error(Errc::kIo, fmt::format("y4m:{}: cannot open the device: {}", path,
                                                 std::strerror(errno)));
      }
      return stream(fd, path);
    }
    if (!S_ISREG(st.st_mode)) {
      return make_error(Errc::kInvalidArgument,
                        fmt::format("y4m:{}: is {}; give a file name (a new or regular file), "
                                    "a fifo, a character device such as /dev/null, or - for "
                                    "standard output",
                                    path, kind_of(st.st_mode)));
    }
  } else if (errno != ENOENT) {
    return make_error(Errc::kIo,
                      fmt::format("y4m:{}: {}; choose a writable path", path, std::strerror(errno)));
  }
  // A regular file or a new one. Through a symlink, the file it names is replaced, not the
  // link; the temporary file lies in the same folder, so the rename never crosses a mount.
  std::error_code ec;
  fs::path target = fs::path(path);
  struct stat lst {};
  if (::lstat(path.c_str(), &lst) == 0 && S_ISLNK(lst.st_mode)) {
    target = fs::weakly_canonical(target, ec);
  }
  if (ec) {
    return make_error(Errc::kIo, fmt::format("y4m:{}: cannot resolve the path: {}", path,
                                             ec.message()));
  }
  const fs::path folder = target.has_parent_path() ? target.parent_path() : fs::path(".");
  std::string temp = (folder / ("." + target.filename().string() + ".XXXXXX.partial")).string();
  const int fd = ::mkostemps(temp.data(), static_cast<int>(std::strlen(".partial")), O_CLOEXEC);
  if (fd < 0) {
    return make_error(Errc::kIo, fmt::format("y4m:{}: cannot create the output file in {}: {}; "
                                             "choose a writable path",
                                             path, folder.string(), std::strerror(errno)));
  }
  // mkostemps() creates 0600; the output gets the replaced file's mode, or 0644.
  struct stat old {};
  ::fchmod(fd, ::stat(target.c_str(), &old) == 0 ? (old.st_mode & 07777) : 0644);
  return std::unique_ptr<Sink>(std::make_unique<Y4mSink>(target.string(), Target::kFile,
                                                         UniqueFd(fd), std::move(temp), format));
}

Result<void> check_y4m_targets(const std::vector<std::string>& paths) {
  std::vector<std::pair<fs::path, std::string>> seen;
  for (const auto& p : paths) {
    if (p == "-") {
      for (const auto& [q, text] : seen) {
        if (text == "-") {
          return make_error(Errc::kInvalidArgument,
                            "y4m:- is named twice: standard output takes one stream");
        }
      }
      seen.emplace_back(fs::path("-"), "-");
      continue;
    }
    std::error_code ec;
    fs::path canon = fs::weakly_canonical(fs::absolute(p, ec), ec);
    if (ec) canon = fs::absolute(p);
    struct stat st {};
    const bool device = ::stat(p.c_str(), &st) == 0 && S_ISCHR(st.st_mode);
    for (const auto& [q, text] : seen) {
      if (!device && q == canon) {
        return make_error(Errc::kInvalidArgument,
                          fmt::format("y4m:{} and y4m:{} are the same file; give each y4m sink "
                                      "its own path",
                                      text, p));
      }
    }
    seen.emplace_back(canon, p);
  }
  return {};
}

}  // namespace guise::io
