// libFuzzer target for the user profile (lib/pipeline/profile.cpp parse_profile): any text
// in profile.json must give a profile or an error naming the file, never a crash, a leak or
// undefined behaviour; a profile it gives must write text that reads back as the same
// text (serialize, parse, serialize). Run by tests/fuzz/run_fuzz.sh.
#include <cstddef>
#include <cstdint>
#include <string>

#include "pipeline/profile.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  auto p = guise::pipeline::parse_profile(text, "fuzz.json");
  if (!p) {
    if (p.error().message.rfind("fuzz.json: ", 0) != 0) __builtin_trap();
    return 0;
  }
  const std::string once = guise::pipeline::serialize_profile(*p);
  auto again = guise::pipeline::parse_profile(once, "fuzz.json");
  if (!again) __builtin_trap();
  if (guise::pipeline::serialize_profile(*again) != once) __builtin_trap();
  return 0;
}
