#pragma once
// A rendered "user" for the expression tests: a built-in avatar driven through its own
// keyframes (neutral, joy, surprise, ...), written as a y4m clip that the tracker follows
// like a camera recording. No registry clip has a person showing expressions on cue.

#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "avatar/avatar.hpp"
#include "core/result.hpp"

namespace guise::eval {

/// \brief One act of a performance: an expression ("neutral" or a keyframe's name) eased
/// into over ease_s from the previous act's, then held to the act's end.
struct Act {
  std::string expression;
  double seconds = 3.6;
};

/// \brief What a performance showed, per frame: the act it belongs to.
struct Performance {
  std::vector<int> act;            ///< index into the script
  std::vector<float> weight;       ///< how far the ease into the act has gone, 0..1
  int fps = 30;
};

/// \brief Renders \p avatar (portrait framing, its own background) through \p script at
/// \p fps into the y4m file \p out (4:2:0, written atomically like `guisectl replay`);
/// an unknown keyframe name is an error naming the avatar's keyframes.
Result<Performance> perform(const avatar::Avatar& avatar, const std::vector<Act>& script,
                            cv::Size size, const std::filesystem::path& out, int fps = 30,
                            double ease_s = 0.3);

}  // namespace guise::eval
