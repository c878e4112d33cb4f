// libFuzzer target for avatar.json (lib/avatar/package.cpp parse_package): any text in a
// package must give an Avatar or an error naming the JSON path, never a crash, a leak or
// undefined behaviour. The package folder is a temporary one with a 64x64 photo
// (face.png), a background (bg.png) and a matte (matte.png), the names the seeds in
// tests/fuzz/corpus/avatar/ use. Run by tests/fuzz/run_fuzz.sh.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <string>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "avatar/package.hpp"

namespace {
std::filesystem::path g_dir;
void remove_dir() {
  std::error_code ec;
  std::filesystem::remove_all(g_dir, ec);
}
}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  char tmpl[] = "/tmp/guise-avatar-fuzz-XXXXXX";
  if (!::mkdtemp(tmpl)) std::abort();
  g_dir = tmpl;
  std::atexit(remove_dir);
  cv::Mat face(64, 64, CV_8UC3, cv::Scalar(90, 120, 200));
  cv::ellipse(face, {32, 34}, {20, 26}, 0, 0, 360, cv::Scalar(150, 180, 230), cv::FILLED);
  cv::Mat matte(64, 64, CV_8UC1, cv::Scalar(0));
  cv::ellipse(matte, {32, 34}, {22, 28}, 0, 0, 360, cv::Scalar(255), cv::FILLED);
  if (!cv::imwrite((g_dir / "face.png").string(), face) ||
      !cv::imwrite((g_dir / "bg.png").string(), cv::Mat(16, 16, CV_8UC3, cv::Scalar(0, 177, 64))) ||
      !cv::imwrite((g_dir / "matte.png").string(), matte)) {
    std::abort();
  }
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  auto avatar = guise::avatar::parse_package(text, g_dir, "fuzz/avatar.json");
  if (!avatar) {
    if (avatar.error().message.find("fuzz/avatar.json") == std::string::npos) __builtin_trap();
    return 0;
  }
  if (avatar->image.empty() || avatar->name.empty()) __builtin_trap();
  return 0;
}
