#include "core/result.hpp"

namespace guise {

/// \brief The one table from error categories to process exit codes (sysexits.h values).
int exit_code_for(Errc code) {
  switch (code) {
    case Errc::kInvalidArgument: return 64;  // EX_USAGE / EX_DATAERR family
    case Errc::kNotFound: return 66;         // EX_NOINPUT
    case Errc::kBusy: return 75;             // EX_TEMPFAIL
    case Errc::kUnsupported: return 69;      // EX_UNAVAILABLE
    case Errc::kIo: return 74;               // EX_IOERR
    case Errc::kCorrupt: return 65;          // EX_DATAERR
    case Errc::kEndOfStream: return 0;
    case Errc::kDeviceLost: return 69;
    case Errc::kTimeout: return 75;
    case Errc::kInternal: return 70;         // EX_SOFTWARE
  }
  return 70;
}

const char* to_string(Errc code) {
  switch (code) {
    case Errc::kInvalidArgument: return "invalid-argument";
    case Errc::kNotFound: return "not-found";
    case Errc::kBusy: return "busy";
    case Errc::kUnsupported: return "unsupported";
    case Errc::kIo: return "io";
    case Errc::kCorrupt: return "corrupt";
    case Errc::kEndOfStream: return "end-of-stream";
    case Errc::kDeviceLost: return "device-lost";
    case Errc::kTimeout: return "timeout";
    case Errc::kInternal: return "internal";
  }
  return "internal";
}

}  // namespace guise
