// libFuzzer target for MJPEG frames from a camera (lib/core/mjpeg_decoder.cpp): any bytes
// a camera delivers must decode or give an error, never a crash, a leak or an out-of-bounds
// write. As in the v4l2 and libcamera sources, the size is peeked first and a frame of
// another size than the negotiated one is refused before decode(); the fuzzer decodes any
// size up to 1024x1024 into a reused image, like the sources' pooled frames. After every
// input a good frame must still decode: one bad frame must not break the decoder for the
// frames after it. Run by tests/fuzz/run_fuzz.sh.
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include <turbojpeg.h>

#include "core/mjpeg_decoder.hpp"

namespace {
guise::MjpegDecoder* g_decoder;
std::vector<std::uint8_t> g_good;  // a 16x16 JPEG
}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  static guise::MjpegDecoder decoder;
  g_decoder = &decoder;
  std::vector<unsigned char> grey(16 * 16 * 3);
  for (std::size_t i = 0; i < grey.size(); ++i) grey[i] = static_cast<unsigned char>(i * 7);
  tjhandle c = tjInitCompress();
  unsigned char* jpeg = nullptr;
  unsigned long len = 0;
  if (!c || tjCompress2(c, grey.data(), 16, 48, 16, TJPF_BGR, &jpeg, &len, TJSAMP_420, 90, 0) != 0) {
    __builtin_trap();
  }
  g_good.assign(jpeg, jpeg + len);
  tjFree(jpeg);
  tjDestroy(c);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  guise::MjpegDecoder& decoder = *g_decoder;
  static cv::Mat bgr;
  struct GoodAfter {  // runs on every return below
    ~GoodAfter() {
      static cv::Mat out;
      if (!g_decoder->decode(g_good, out) || out.cols != 16) __builtin_trap();
    }
  } good_after;
  const std::span<const std::uint8_t> jpeg(data, size);
  auto peeked = decoder.peek_size(jpeg);
  if (!peeked) return 0;
  if (peeked->width <= 0 || peeked->height <= 0) __builtin_trap();
  if (peeked->width > 1024 || peeked->height > 1024) return 0;  // not the negotiated size
  if (decoder.decode(jpeg, bgr)) {
    if (bgr.cols != peeked->width || bgr.rows != peeked->height || bgr.type() != CV_8UC3) {
      __builtin_trap();
    }
  }
  return 0;
}
