#pragma once
// Shared helpers of the track tests: registry data as gray images, the tracker.

#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "support/data.hpp"
#include "track/tracker.hpp"

namespace guise::track::test {

inline std::vector<cv::Mat> carphone_gray() {
  std::vector<cv::Mat> frames;
  cv::VideoCapture cap(guise::test::data_path("carphone.mp4").string());
  cv::Mat bgr;
  while (cap.read(bgr)) {
    cv::Mat g;
    cv::cvtColor(bgr, g, cv::COLOR_BGR2GRAY);
    frames.push_back(g);
  }
  return frames;
}

inline cv::Mat gray_image(const std::string& name) {
  return cv::imread(guise::test::data_path(name).string(), cv::IMREAD_GRAYSCALE);
}

/// The 176x144 clip scaled to 640x480 (the tracker's working size in the daemon).
inline cv::Mat upscale_640(const cv::Mat& g) {
  cv::Mat out;
  cv::resize(g, out, cv::Size(640, 480), 0, 0, cv::INTER_LINEAR);
  return out;
}

inline TimestampNs frame_time(int i) { return static_cast<TimestampNs>(i) * 33'333'333; }

/// One tracker per test binary: loading dlib's model takes ~1 s.
inline Tracker make_tracker(TrackerOptions o = {}) {
  auto t = Tracker::create(o);
  if (!t) {
    ADD_FAILURE() << t.error().message;
    std::abort();
  }
  return std::move(t.value());
}

}  // namespace guise::track::test
