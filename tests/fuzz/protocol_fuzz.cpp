// libFuzzer target for the control protocol's request parser and checker
// (lib/ipc/protocol.cpp): any bytes must give a Request or a coded error, never a crash,
// a leak or undefined behaviour. Built with ASan+UBSan by tests/fuzz/run_protocol_fuzz.sh.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "ipc/protocol.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view line(reinterpret_cast<const char*>(data), size);
  auto parsed = guise::ipc::parse_request(line);
  if (auto* req = std::get_if<guise::ipc::Request>(&parsed)) {
    auto err = guise::ipc::check_request(*req);
    const std::string reply = err ? guise::ipc::error_line(req->id, err->code, err->message)
                                  : guise::ipc::result_line(req->id, req->args);
    if (reply.empty() || reply.back() != '\n') __builtin_trap();
  } else {
    const auto& e = std::get<guise::ipc::ProtocolError>(parsed);
    if (guise::ipc::error_line(std::nullopt, e.code, e.message).back() != '\n') __builtin_trap();
  }
  return 0;
}
