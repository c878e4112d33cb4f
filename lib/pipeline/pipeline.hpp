#pragma once

#include <filesystem>
#include <memory>
#include <string>
#include <string_view>

#include <opencv2/core.hpp>

#include "avatar/avatar.hpp"
#include "core/frame.hpp"
#include "core/result.hpp"
#include "io/sink.hpp"
#include "render/framing.hpp"
#include "render/neutral_renderer.hpp"

namespace guise::pipeline {

/// \brief What the per-frame chain needs to know.
struct Settings {
  io::OutputFormat output;
  render::Framing framing = render::Framing::kPortrait;
  cv::Scalar background{0, 0, 0};
  std::string avatar = "mask";
  std::filesystem::path avatar_dir;
};

/// \brief One frame, end to end, synchronously: camera frame -> face state -> avatar
/// shape -> rendered frame. Used live by guised (from its processing thread) and offline by
/// `guisectl replay`, so both produce the same frames.
///
/// Output frames come from a pool owned here; the pipeline must outlive them. Not
/// thread-safe: one thread calls process() / neutral() / use_avatar().
class Pipeline {
 public:
  static Result<std::unique_ptr<Pipeline>> create(const Settings& settings);

  /// \brief Renders the avatar driven by \p camera. Camera pixels never reach the
  /// result except through the oral-cavity compositor.
  Result<RenderedFrame> process(const CameraFrame& camera);
  /// \brief The avatar in its neutral pose (no face yet, face lost, camera stalled).
  Result<RenderedFrame> neutral();
  /// \brief The last rendered state again, with the current avatar (after a switch, so the
  /// new avatar shows at the next output tick rather than after the next camera frame).
  Result<RenderedFrame> rerender();
  /// \brief Switches avatar; on error the current avatar stays in use.
  Result<void> use_avatar(std::string_view ref);
  /// \brief Switches to an avatar loaded elsewhere (the daemon loads it off the frame path).
  void use_avatar(avatar::Avatar avatar);
  /// \brief Loads an avatar reference the way use_avatar() would, without switching.
  Result<avatar::Avatar> load(std::string_view ref) const;
  const std::string& avatar_name() const { return avatar_.name; }
  const Settings& settings() const { return settings_; }
  /// \brief The sequence number the next rendered frame will carry.
  std::uint64_t next_sequence() const { return sequence_; }

 private:
  explicit Pipeline(const Settings& settings);
  Result<RenderedFrame> acquire(std::uint64_t sequence, TimestampNs timestamp);


  Settings settings_;
  BufferPool pool_;
  avatar::Avatar avatar_;
  render::NeutralRenderer neutral_;
  std::uint64_t sequence_ = 0;  ///< every rendered frame gets the next number
};

}  // namespace guise::pipeline
