#include "avatar/image_file.hpp"

#include <sys/stat.h>

#include <array>
#include <cerrno>
#include <cstdint>
#include <cstring>
#include <fstream>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>

namespace guise::avatar {
namespace {

std::uint32_t be32(const unsigned char* p) {
  return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) |
         p[3];
}
std::uint16_t be16(const unsigned char* p) { return static_cast<std::uint16_t>((p[0] << 8) | p[1]); }
std::uint32_t le32(const unsigned char* p) {
  return std::uint32_t{p[0]} | (std::uint32_t{p[1]} << 8) | (std::uint32_t{p[2]} << 16) |
         (std::uint32_t{p[3]} << 24);
}

Error unreadable(const std::filesystem::path& path, const char* why) {
  return Error{Errc::kCorrupt, fmt::format("{}: {}; use a PNG or JPEG image", path.string(), why)};
}

// JPEG: the first start-of-frame marker (SOF0..SOF15 but DHT, JPG, DAC) holds the size.
Result<cv::Size> jpeg_size(std::ifstream& in, const std::filesystem::path& path) {
  for (int markers = 0; markers < 4096; ++markers) {
    int c = in.get();
    while (c == 0xFF) c = in.get();  // fill bytes
    if (c < 0) break;
    if (c == 0xD8 || (c >= 0xD0 && c <= 0xD7) || c == 0x01) continue;  // no length
    unsigned char len[2];
    if (!in.read(reinterpret_cast<char*>(len), 2)) break;
    const int n = be16(len);
    if (n < 2) break;
    if (c >= 0xC0 && c <= 0xCF && c != 0xC4 && c != 0xC8 && c != 0xCC) {
      unsigned char sof[5];
      if (!in.read(reinterpret_cast<char*>(sof), 5)) break;
      return cv::Size(be16(sof + 3), be16(sof + 1));
    }
    in.seekg(n - 2, std::ios::cur);
    // The next marker must start with 0xFF.
    if (in.peek() != 0xFF) break;
  }
  return unreadable(path, "a JPEG file without a readable frame header");
}

// PPM/PGM (P2/P3/P5/P6): "P6 <w> <h> <max>" with comments.
Result<cv::Size> pnm_size(std::ifstream& in, const std::filesystem::path& path) {
  long v[2] = {0, 0};
  for (long& x : v) {
    int c = in.get();
    for (;;) {
      if (c == '#') {
        while (c >= 0 && c != '\n') c = in.get();
      } else if (c == ' ' || c == '\t' || c == '\n' || c == '\r') {
        c = in.get();
      } else {
        break;
      }
    }
    if (c < '0' || c > '9') return unreadable(path, "a PPM file with a bad header");
    while (c >= '0' && c <= '9') {
      x = x * 10 + (c - '0');
      if (x > 1'000'000'000) return unreadable(path, "a PPM file with a bad header");
      c = in.get();
    }
  }
  return cv::Size(static_cast<int>(v[0]), static_cast<int>(v[1]));
}

}  // namespace

Result<cv::Size> image_file_size(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    return Error{Errc::kNotFound, fmt::format("{}: cannot open: {}", path.string(), std::strerror(errno))};
  }
  std::array<unsigned char, 26> h{};
  in.read(reinterpret_cast<char*>(h.data()), 2);
  if (in.gcount() < 2) return unreadable(path, "an empty or truncated file");
  if (h[0] == 0xFF && h[1] == 0xD8) return jpeg_size(in, path);
  if (h[0] == 'P' && (h[1] == '2' || h[1] == '3' || h[1] == '5' || h[1] == '6')) {
    return pnm_size(in, path);
  }
  in.read(reinterpret_cast<char*>(h.data()) + 2, 24);
  if (in.gcount() < 24) return unreadable(path, "a truncated image header");
  static constexpr unsigned char kPng[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  if (std::memcmp(h.data(), kPng, 8) == 0 && std::memcmp(h.data() + 12, "IHDR", 4) == 0) {
    const std::uint32_t w = be32(h.data() + 16), ht = be32(h.data() + 20);
    if (w > 0x7fffffff || ht > 0x7fffffff) return unreadable(path, "a PNG file with a bad header");
    return cv::Size(static_cast<int>(w), static_cast<int>(ht));
  }
  if (h[0] == 'B' && h[1] == 'M') {
    const std::int32_t w = static_cast<std::int32_t>(le32(h.data() + 18));
    const std::int32_t ht = static_cast<std::int32_t>(le32(h.data() + 22));
    if (w <= 0 || ht == 0 || ht == INT32_MIN) return unreadable(path, "a BMP file with a bad header");
    return cv::Size(w, ht < 0 ? -ht : ht);
  }
  return unreadable(path, "not a PNG, JPEG, PPM or BMP file");
}

Result<cv::Mat> read_image_file(const std::filesystem::path& path, int flags, const char* what) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    return Error{Errc::kNotFound, fmt::format("{} {} not found: {}", what, path.string(),
                                             std::strerror(errno))};
  }
  if (!S_ISREG(st.st_mode)) {
    return Error{Errc::kInvalidArgument,
                 fmt::format("{} {} is not a regular file: give the path of a PNG or JPEG image",
                             what, path.string())};
  }
  auto size = image_file_size(path);
  if (!size) return size.error();
  if (size->width < 1 || size->height < 1 || size->width > kMaxImageSide ||
      size->height > kMaxImageSide) {
    return Error{Errc::kInvalidArgument,
                 fmt::format("{} {} is {}x{} pixels; guise takes 1..{} per side: scale it down "
                             "(e.g. ffmpeg -i IN -vf scale=2048:-1 OUT.png)",
                             what, path.string(), size->width, size->height, kMaxImageSide)};
  }
  cv::Mat img = cv::imread(path.string(), flags);
  if (img.empty()) {
    return Error{Errc::kCorrupt, fmt::format("{} {} cannot be decoded: use a PNG or JPEG file",
                                            what, path.string())};
  }
  return img;
}

}  // namespace guise::avatar
