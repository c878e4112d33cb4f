#include "render/neutral_renderer.hpp"

#include <opencv2/imgproc.hpp>

#include "render/access.hpp"

namespace guise::render {

NeutralRenderer::NeutralRenderer(cv::Size output, Framing framing, cv::Scalar background)
    : output_(output), framing_(framing), background_(background) {
  framed_.create(output_, CV_8UC3);
  framed_.setTo(background_);
}

void NeutralRenderer::set_avatar(const avatar::Avatar& avatar) {
  const cv::Mat m = framing_transform(avatar, output_, framing_);
  // Portrait crops extend the avatar's own border (hair, background) past the image
  // edge; letterbox shows bars in the background colour.
  const int border = framing_ == Framing::kLetterbox ? cv::BORDER_CONSTANT : cv::BORDER_REPLICATE;
  cv::warpAffine(avatar.image, framed_, m, output_, cv::INTER_LINEAR, border, background_);
}

void NeutralRenderer::render(RenderedFrame& out) const {
  framed_.copyTo(out.mutable_pixels(RenderAccess::key()));
}

}  // namespace guise::render
