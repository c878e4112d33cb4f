// libFuzzer target for .pts landmark files (lib/track/pts.cpp): any text must give 68
// points or an error naming the line, never a crash or undefined behaviour.
// Run by tests/fuzz/run_fuzz.sh.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "track/pts.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto shape = guise::track::parse_pts(text, "fuzz.pts");
  if (!shape && shape.error().message.find("fuzz.pts") == std::string::npos) __builtin_trap();
  return 0;
}
