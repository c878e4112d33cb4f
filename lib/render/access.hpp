#pragma once

#include "core/frame.hpp"

namespace guise {

/// \brief Grants RenderKey, the right to write a RenderedFrame's pixels.
///
/// Only lib/render uses this (tests/render/privacy_structure_test.sh checks it). The one
/// function there that reads camera pixels into a rendered frame is the oral-cavity
/// compositor, which takes the tracker's confidence as an argument.
class RenderAccess {
 public:
  static RenderKey key() { return RenderKey{}; }
};

}  // namespace guise
