#pragma once

#include <opencv2/core.hpp>

#include "avatar/avatar.hpp"
#include "core/frame.hpp"
#include "core/result.hpp"
#include "render/framing.hpp"

namespace guise::render {

/// \brief Renders the avatar in its neutral pose: the framed avatar image, computed once
/// per avatar switch and copied into each output frame. It is what the output shows
/// before the first face, when tracking is lost and when the camera stalls.
class NeutralRenderer {
 public:
  NeutralRenderer(cv::Size output, Framing framing, cv::Scalar background);

  /// \brief Frames \p avatar for the output (once per avatar switch; allocates).
  void set_avatar(const avatar::Avatar& avatar);
  /// \brief Writes the neutral avatar into \p out (allocation-free).
  void render(RenderedFrame& out) const;
  const cv::Mat& framed() const { return framed_; }

 private:
  cv::Size output_;
  Framing framing_;
  cv::Scalar background_;
  cv::Mat framed_;
};

}  // namespace guise::render
