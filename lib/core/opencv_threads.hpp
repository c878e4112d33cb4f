#pragma once
// OpenCV's worker threads in guise's programs.
//
// Debian's OpenCV runs cv::parallel_for_ (resize, blur, colour conversion and the like) on a
// TBB pool of one worker a core. OpenCV documents OPENCV_FOR_THREADS_NUM as the size of that
// pool, but reads it only when cv::setNumThreads(-1) asks it to, which nothing does by itself.

namespace guise {

// Makes OpenCV use the OPENCV_FOR_THREADS_NUM its environment names (1: no workers, every
// parallel_for_ runs on the calling thread); unset or 0, one worker a core, as before.
// Call it once, at the start of main(), before any OpenCV work.
void use_opencv_threads_from_environment();

}  // namespace guise
