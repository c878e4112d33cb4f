#pragma once

#include <sys/mman.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <utility>

namespace guise::io {

/// \brief Owns one file descriptor; closes it on destruction. Move-only.
class UniqueFd {
 public:
  UniqueFd() = default;
  explicit UniqueFd(int fd) : fd_(fd) {}
  UniqueFd(UniqueFd&& other) noexcept : fd_(std::exchange(other.fd_, -1)) {}
  UniqueFd& operator=(UniqueFd&& other) noexcept {
    if (this != &other) reset(std::exchange(other.fd_, -1));
    return *this;
  }
  UniqueFd(const UniqueFd&) = delete;
  UniqueFd& operator=(const UniqueFd&) = delete;
  ~UniqueFd() { reset(); }

  int get() const { return fd_; }
  bool valid() const { return fd_ >= 0; }
  explicit operator bool() const { return valid(); }
  /// \brief Closes the current descriptor (if any) and takes \p fd.
  void reset(int fd = -1) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = fd;
  }
  int release() { return std::exchange(fd_, -1); }

 private:
  int fd_ = -1;
};

/// \brief Owns one mmap()ed region; unmaps it on destruction. Move-only.
class MappedRegion {
 public:
  MappedRegion() = default;
  /// \brief Maps \p length bytes of \p fd at \p offset; check valid() afterwards.
  MappedRegion(int fd, std::size_t length, off_t offset, int prot = PROT_READ | PROT_WRITE)
      : length_(length) {
    void* p = ::mmap(nullptr, length, prot, MAP_SHARED, fd, offset);
    if (p != MAP_FAILED) data_ = p;
  }
  MappedRegion(MappedRegion&& other) noexcept
      : data_(std::exchange(other.data_, nullptr)), length_(std::exchange(other.length_, 0)) {}
  MappedRegion& operator=(MappedRegion&& other) noexcept {
    if (this != &other) {
      unmap();
      data_ = std::exchange(other.data_, nullptr);
      length_ = std::exchange(other.length_, 0);
    }
    return *this;
  }
  MappedRegion(const MappedRegion&) = delete;
  MappedRegion& operator=(const MappedRegion&) = delete;
  ~MappedRegion() { unmap(); }

  bool valid() const { return data_ != nullptr; }
  const std::uint8_t* data() const { return static_cast<const std::uint8_t*>(data_); }
  std::size_t size() const { return length_; }

 private:
  void unmap() {
    if (data_) ::munmap(data_, length_);
    data_ = nullptr;
  }
  void* data_ = nullptr;
  std::size_t length_ = 0;
};

}  // namespace guise::io
