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
#include "pipeline/pipeline.hpp"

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

/// \brief Replays \p clip through a Pipeline built from \p settings with the guided
/// capture of the neutral face and \p expressions (Pipeline::start_expression_capture();
/// empty: the neutral face alone, as `guisectl calibrate` captures it) from its first
/// frame, and returns the profile made. \p events, if given, receives what the capture
/// said. An error when the clip ends before the capture does, with its last refusal.
Result<pipeline::UserProfile> capture_profile(const std::filesystem::path& clip,
                                              const pipeline::Settings& settings,
                                              std::vector<std::string> expressions,
                                              std::vector<pipeline::CaptureEvent>* events = nullptr);

/// \brief \p user's profile with \p donor's expressions moved onto it: each is \p user's
/// neutral plus the donor's change from its own neutral, scaled by the ratio of the two
/// neutrals' eye distances (both pose-normalised, model millimetres). The quality
/// benchmark's stand-in for expressions its clip's person never shows on cue.
pipeline::UserProfile transplant_expressions(const pipeline::UserProfile& user,
                                             const pipeline::UserProfile& donor);

/// \brief A user profile for \p clip, whose person never smiles or looks surprised on
/// cue, made in two parts: the neutral face captured from \p clip as `guisectl calibrate`
/// captures it, and the joy and surprise the guided capture records of the cartoon
/// performing its own keyframes (perform(), into a temporary folder removed after), moved
/// onto that neutral (transplant_expressions()). The quality benchmark's and its test's
/// profile; \p settings are the replays' (the output size matters to the tracker's input).
Result<pipeline::UserProfile> stand_in_profile(const std::filesystem::path& clip,
                                               const pipeline::Settings& settings);

}  // namespace guise::eval
