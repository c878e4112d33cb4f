#include "runtime/stats_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>

#include <fmt/format.h>

namespace guise::runtime {

namespace {

/// True when \p path names something that is there and is not a regular file (a device
/// such as /dev/stdout, a fifo): written in place, never replaced by a rename.
bool is_special_file(const std::string& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0 && !S_ISREG(st.st_mode);
}

Error cannot_write(const std::string& path) {
  return make_error(Errc::kIo, fmt::format("--stats {}: cannot write the file: {}", path,
                                           std::strerror(errno)));
}

}  // namespace

Result<void> check_stats_path(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode)) {
    return make_error(Errc::kInvalidArgument,
                      fmt::format("--stats {}: is a folder; name a file in it, e.g. {}/stats.json",
                                  path, path));
  }
  if (is_special_file(path)) {
    if (::access(path.c_str(), W_OK) != 0) {
      return make_error(Errc::kIo, fmt::format("--stats {}: cannot write it: {}", path,
                                               std::strerror(errno)));
    }
    return {};
  }
  const std::string tmp = path + ".partial";
  const bool existed = ::access(tmp.c_str(), F_OK) == 0;
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_CLOEXEC | O_NONBLOCK, 0644);
  if (fd < 0) {
    return make_error(Errc::kIo, fmt::format("--stats {}: cannot create {}: {}; choose a folder "
                                             "you may write to", path, tmp, std::strerror(errno)));
  }
  ::close(fd);
  if (!existed) ::unlink(tmp.c_str());
  return {};
}

Result<void> write_stats(const std::string& path, const nlohmann::json& stats) {
  if (is_special_file(path)) {
    std::ofstream f(path);
    f << stats.dump(2) << '\n';
    if (!f.flush()) return cannot_write(path);
    return {};
  }
  const std::string tmp = path + ".partial";
  {
    std::ofstream f(tmp);
    f << stats.dump(2) << '\n';
    if (!f.flush()) {
      const Error e = cannot_write(path);
      f.close();
      std::remove(tmp.c_str());
      return e;
    }
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) return cannot_write(path);
  return {};
}

}  // namespace guise::runtime
