// libFuzzer target for the TOML config (lib/config): any text in guise.toml or a drop-in
// must give a Config or an error naming the line, never a crash, a leak or undefined
// behaviour; a Config it gives must pass validate(), and applying the same text on top of
// it (as a drop-in does) must work too. Run by tests/fuzz/run_fuzz.sh.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "config/config.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto config = guise::config::parse_config(text, "fuzz.toml");
  if (!config) {
    if (config.error().message.empty()) __builtin_trap();
    return 0;
  }
  if (!guise::config::validate(*config)) __builtin_trap();  // parsed means valid
  if (!guise::config::apply_config(*config, text, "fuzz.toml")) __builtin_trap();
  return 0;
}
