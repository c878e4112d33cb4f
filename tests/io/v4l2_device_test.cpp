#include "io/v4l2_device.hpp"

#include <linux/videodev2.h>

#include <vector>

#include <gtest/gtest.h>

namespace guise::io::v4l2 {
namespace {

DeviceCaps node(std::string path, std::string card, std::string bus, std::uint32_t caps,
                std::string driver = "uvcvideo") {
  DeviceCaps d;
  d.path = std::move(path);
  d.card = std::move(card);
  d.bus_info = std::move(bus);
  d.driver = std::move(driver);
  d.capabilities = d.device_caps = caps;
  return d;
}

constexpr std::uint32_t kCapture = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING;
constexpr std::uint32_t kMeta = V4L2_CAP_META_CAPTURE | V4L2_CAP_STREAMING;
constexpr std::uint32_t kOutput = V4L2_CAP_VIDEO_OUTPUT | V4L2_CAP_STREAMING;

TEST(V4l2Device, CapsClassifyNodes) {
  const auto cam = node("/dev/video0", "HD Webcam", "usb-1", kCapture);
  EXPECT_TRUE(cam.capture());
  EXPECT_FALSE(cam.output());
  EXPECT_FALSE(cam.loopback());
  EXPECT_EQ(cam.describe(), "/dev/video0 (HD Webcam, uvcvideo)");
  const auto lb = node("/dev/video10", "guise", "platform:v4l2loopback-000", kOutput,
                       std::string(kLoopbackDriver));
  EXPECT_TRUE(lb.loopback());
  EXPECT_TRUE(lb.output());
  EXPECT_FALSE(lb.capture());
  EXPECT_TRUE(node("/dev/video3", "ISP", "", V4L2_CAP_VIDEO_CAPTURE_MPLANE).capture_mplane());
}

TEST(V4l2Device, FindByCardPrefersExactThenCaselessThenSubstring) {
  const std::vector<DeviceCaps> devices = {
      node("/dev/video0", "HD Webcam C270", "usb-1", kCapture),
      node("/dev/video1", "HD Webcam C270", "usb-1", kMeta),
      node("/dev/video2", "hd webcam", "usb-2", kCapture),
      node("/dev/video4", "HD Webcam", "usb-3", kCapture),
  };
  EXPECT_EQ(find_by_card(devices, "HD Webcam"), "/dev/video4");       // exact
  EXPECT_EQ(find_by_card(devices, "HD WEBCAM"), "/dev/video2");       // caseless
  EXPECT_EQ(find_by_card(devices, "c270"), "/dev/video0");            // substring, capture node
  EXPECT_EQ(find_by_card(devices, "Logitech"), std::nullopt);
  EXPECT_EQ(find_by_card(devices, ""), std::nullopt);
}

TEST(V4l2Device, FindByCardFallsBackToNonCaptureNodes) {
  // An idle exclusive_caps loopback device is output-only; naming it must still find it so
  // the source can say why it cannot read from it.
  const std::vector<DeviceCaps> devices = {
      node("/dev/video10", "guise", "platform:v4l2loopback-000", kOutput,
           std::string(kLoopbackDriver)),
  };
  EXPECT_EQ(find_by_card(devices, "guise"), "/dev/video10");
}

TEST(V4l2Device, ReopenFindsTheCameraUnderANewNode) {
  // Unplugged from /dev/video0, back as /dev/video2 while another camera took /dev/video0.
  const std::vector<DeviceCaps> devices = {
      node("/dev/video0", "Other Cam", "usb-9", kCapture),
      node("/dev/video2", "HD Webcam", "usb-1", kCapture),
      node("/dev/video3", "HD Webcam", "usb-1", kMeta),
  };
  EXPECT_EQ(pick_reopen_device(devices, "HD Webcam", "usb-1", "/dev/video0"), "/dev/video2");
}

TEST(V4l2Device, ReopenPrefersSameBusThenSameCardThenOldPath) {
  const std::vector<DeviceCaps> two_same = {
      node("/dev/video0", "HD Webcam", "usb-2", kCapture),
      node("/dev/video2", "HD Webcam", "usb-1", kCapture),
  };
  EXPECT_EQ(pick_reopen_device(two_same, "HD Webcam", "usb-1", "/dev/video0"), "/dev/video2");
  EXPECT_EQ(pick_reopen_device(two_same, "HD Webcam", "usb-7", "/dev/video9"), "/dev/video0");
  const std::vector<DeviceCaps> renamed = {node("/dev/video0", "HD Webcam v2", "usb-1", kCapture)};
  EXPECT_EQ(pick_reopen_device(renamed, "HD Webcam", "usb-1", "/dev/video0"), "/dev/video0");
  EXPECT_EQ(pick_reopen_device({}, "HD Webcam", "usb-1", "/dev/video0"), std::nullopt);
  const std::vector<DeviceCaps> meta_only = {node("/dev/video0", "HD Webcam", "usb-1", kMeta)};
  EXPECT_EQ(pick_reopen_device(meta_only, "HD Webcam", "usb-1", "/dev/video0"), std::nullopt);
}

TEST(V4l2Device, ReopenWaitsForALoopbackProducerRatherThanTakeTheStaleFormat) {
  // exclusive_caps=1: capture only while a producer streams; capture and output at once
  // when the producer left while a reader held the node (the old format, nobody writing).
  const std::string lb(kLoopbackDriver);
  const std::string bus = "platform:v4l2loopback-000";
  const auto streaming = node("/dev/video10", "vm-camera", bus, kCapture, lb);
  const auto stale = node("/dev/video10", "vm-camera", bus, kCapture | kOutput, lb);
  const auto idle = node("/dev/video10", "vm-camera", bus, kOutput, lb);
  EXPECT_FALSE(streaming.loopback_without_producer());
  EXPECT_TRUE(stale.loopback_without_producer());
  EXPECT_FALSE(idle.loopback_without_producer());
  EXPECT_FALSE(node("/dev/video0", "HD Webcam", "usb-1", kCapture | kOutput)
                   .loopback_without_producer()) << "only v4l2loopback nodes";

  const std::vector<DeviceCaps> with_stale = {node("/dev/video0", "HD Webcam", "usb-1", kCapture),
                                              stale};
  const auto fresh = without_stale_loopbacks(with_stale);
  ASSERT_EQ(fresh.size(), 1u);
  EXPECT_EQ(fresh[0].path, "/dev/video0");
  EXPECT_EQ(pick_reopen_device(fresh, "vm-camera", bus, "/dev/video10"), std::nullopt);
  // ... the producer left, then nobody held the node: output only, still not a camera
  EXPECT_EQ(pick_reopen_device(std::vector<DeviceCaps>{idle}, "vm-camera", bus, "/dev/video10"),
            std::nullopt);
  // ... a producer streams again (at whatever size): the camera is back
  const std::vector<DeviceCaps> back = {streaming};
  EXPECT_EQ(pick_reopen_device(without_stale_loopbacks(back), "vm-camera", bus, "/dev/video10"),
            "/dev/video10");
}

TEST(V4l2Device, OpenNodeExplainsMissingAndNonDevices) {
  auto missing = open_node("/dev/video-guise-missing");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.error().code, Errc::kNotFound);
  auto dir = open_node("/");
  ASSERT_FALSE(dir.ok());
  EXPECT_NE(dir.error().message.find("'/'"), std::string::npos) << dir.error().message;
}

TEST(V4l2Device, ListsVideoNodesInNumericOrder) {
  const auto nodes = list_video_nodes();
  for (std::size_t i = 1; i < nodes.size(); ++i) {
    EXPECT_LT(std::stoi(nodes[i - 1].substr(10)), std::stoi(nodes[i].substr(10)));
  }
}

}  // namespace
}  // namespace guise::io::v4l2
