#include "io/y4m_sink.hpp"

#include <sys/stat.h>

#include <filesystem>
#include <fstream>
#include <thread>

#include <gtest/gtest.h>

#include "render/access.hpp"
#include "support/data.hpp"

namespace guise::io {
namespace {

namespace fs = std::filesystem;

RenderedFrame grey_frame(BufferPool& pool, int level) {
  RenderedFrame f(*pool.acquire(), 0, 0);
  f.mutable_pixels(RenderAccess::key()).setTo(cv::Scalar::all(level));
  return f;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

TEST(Y4mSink, WritesHeaderAndFramesAndPublishesOnClose) {
  const auto dir = test::temp_dir("y4m");
  const auto path = dir / "out.y4m";
  const OutputFormat fmt{64, 48, 25, PixelFormat::kI420};
  BufferPool pool(64, 48, CV_8UC3, 2);
  {
    auto sink = open_y4m_sink({"y4m", path.string(), {}}, fmt);
    ASSERT_TRUE(sink.ok()) << sink.error().message;
    for (int i = 0; i < 3; ++i) ASSERT_TRUE((*sink)->write(grey_frame(pool, 128)).ok());
    EXPECT_FALSE(fs::exists(path)) << "the file appears only when complete";
    EXPECT_TRUE(fs::exists(path.string() + ".partial"));
  }
  ASSERT_TRUE(fs::exists(path));
  EXPECT_FALSE(fs::exists(path.string() + ".partial"));
  const std::string data = slurp(path);
  const std::string header = "YUV4MPEG2 W64 H48 F25:1 Ip A1:1 C420jpeg\n";
  ASSERT_EQ(data.substr(0, header.size()), header);
  const std::size_t frame = 6 + 64 * 48 * 3 / 2;
  EXPECT_EQ(data.size(), header.size() + 3 * frame);
  EXPECT_EQ(data.substr(header.size(), 6), "FRAME\n");
}

TEST(Y4mSink, RefusesUnwritablePathsAndOddSizes) {
  auto bad = open_y4m_sink({"y4m", "/nonexistent-dir/out.y4m", {}}, {64, 48, 30, PixelFormat::kI420});
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().code, Errc::kIo);
  EXPECT_NE(bad.error().message.find("/nonexistent-dir/out.y4m"), std::string::npos);
  auto odd = open_y4m_sink({"y4m", "/tmp/x.y4m", {}}, {63, 48, 30, PixelFormat::kI420});
  ASSERT_FALSE(odd.ok());
  EXPECT_EQ(odd.error().code, Errc::kInvalidArgument);
}

TEST(Y4mSink, FifoDropsUntilAReaderComesAndSurvivesItLeaving) {
  const auto dir = test::temp_dir("fifo");
  const auto path = dir / "cam.y4m";
  ASSERT_EQ(mkfifo(path.c_str(), 0600), 0);
  const OutputFormat fmt{32, 16, 30, PixelFormat::kI420};
  BufferPool pool(32, 16, CV_8UC3, 2);
  auto sink = open_y4m_sink({"y4m", path.string(), {}}, fmt);
  ASSERT_TRUE(sink.ok()) << sink.error().message;
  EXPECT_TRUE((*sink)->write(grey_frame(pool, 10)).ok()) << "no reader: dropped, not an error";

  for (int round = 0; round < 2; ++round) {
    std::string got;
    std::thread reader([&] {
      std::ifstream in(path, std::ios::binary);
      char buf[4096];
      in.read(buf, 100);
      got.assign(buf, static_cast<std::size_t>(in.gcount()));
    });
    // Keep writing until the reader has what it wanted and closed the fifo (EPIPE).
    while (got.empty()) {
      ASSERT_TRUE((*sink)->write(grey_frame(pool, 10)).ok());
      std::this_thread::yield();
    }
    reader.join();
    EXPECT_EQ(got.substr(0, 9), "YUV4MPEG2") << "each new reader gets a stream header";
    for (int i = 0; i < 5; ++i) EXPECT_TRUE((*sink)->write(grey_frame(pool, 10)).ok());
  }
}

}  // namespace
}  // namespace guise::io
