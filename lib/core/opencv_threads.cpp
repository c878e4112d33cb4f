#include "core/opencv_threads.hpp"

#include <opencv2/core/utility.hpp>

namespace guise {

void use_opencv_threads_from_environment() { cv::setNumThreads(-1); }

}  // namespace guise
