#include "core/opencv_threads.hpp"

#include <cstdlib>
#include <mutex>
#include <set>
#include <thread>

#include <gtest/gtest.h>
#include <opencv2/core/utility.hpp>

namespace guise {
namespace {

// The threads one cv::parallel_for_ over 64 stripes ran on.
std::set<std::thread::id> threads_of_a_parallel_for() {
  std::set<std::thread::id> ids;
  std::mutex m;
  cv::parallel_for_(cv::Range(0, 64), [&](const cv::Range& r) {
    volatile double sink = 0;  // some work a stripe, so that a worker can take one
    for (int i = r.start * 100000; i < r.end * 100000; ++i) sink = sink + i;
    std::lock_guard lock(m);
    ids.insert(std::this_thread::get_id());
  });
  return ids;
}

// OpenCV reads the variable once per process, so each case runs in a process of its own.
class OpenCvThreads : public ::testing::Test {
 protected:
  void SetUp() override { GTEST_FLAG_SET(death_test_style, "threadsafe"); }
};

TEST_F(OpenCvThreads, OneMeansEveryParallelForRunsOnTheCallingThread) {
  EXPECT_EXIT(
      {
        setenv("OPENCV_FOR_THREADS_NUM", "1", 1);
        use_opencv_threads_from_environment();
        const auto ids = threads_of_a_parallel_for();
        const bool caller_only = ids.size() == 1 && ids.count(std::this_thread::get_id()) == 1;
        std::exit(cv::getNumThreads() == 1 && caller_only ? 0 : 1);
      },
      ::testing::ExitedWithCode(0), "");
}

TEST_F(OpenCvThreads, UnsetMeansOneWorkerACore) {
  EXPECT_EXIT(
      {
        unsetenv("OPENCV_FOR_THREADS_NUM");
        use_opencv_threads_from_environment();
        std::exit(cv::getNumThreads() == cv::getNumberOfCPUs() ? 0 : 1);
      },
      ::testing::ExitedWithCode(0), "");
}

TEST_F(OpenCvThreads, ANumberSetsTheWorkerCount) {
  EXPECT_EXIT(
      {
        setenv("OPENCV_FOR_THREADS_NUM", "3", 1);
        use_opencv_threads_from_environment();
        std::exit(cv::getNumThreads() == 3 ? 0 : 1);
      },
      ::testing::ExitedWithCode(0), "");
}

}  // namespace
}  // namespace guise
