// libFuzzer target for source and sink specs (lib/io/spec.cpp): any text given to
// --source, --sink or the config must give a Spec or a clear error, never a crash or
// undefined behaviour; so must reading its options back. Run by tests/fuzz/run_fuzz.sh.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "io/spec.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto spec = guise::io::parse_spec(text, "source");
  if (!spec) {
    if (spec.error().message.empty()) __builtin_trap();
    return 0;
  }
  if (spec->kind.empty()) __builtin_trap();  // a spec without a kind is an error
  for (const auto& [key, value] : spec->options) {
    if (key.empty()) __builtin_trap();
    (void)spec->flag(key, false);
    (void)spec->integer(key, 0);
  }
  (void)spec->str();
  return 0;
}
