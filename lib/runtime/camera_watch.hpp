#pragma once

#include "core/clock.hpp"
#include "core/result.hpp"

namespace guise::runtime {

/// \brief The capture thread's reopen policy: when the camera counts as stalled, when a
/// stalled or lost camera is opened again, and how often a failed reopen is retried.
///
/// It only keeps times; the capture thread tells it what happened and at what time, and
/// asks what to do next. So a test plays a stall, a loss and failed reopens through at the
/// times it chooses, without waiting.
///
/// - A camera that gives no frame for `stall_ns` is stalled: the output shows the neutral
///   avatar. After `restart_after_stalls` times that long, the device is let go and opened
///   again at once (a producer may have switched format, which it cannot do while guised
///   holds the device).
/// - A lost device (unplugged) is reopened `reopen_ns` later; a reopen that fails is
///   retried every `reopen_ns`.
class CameraWatch {
 public:
  struct Options {
    TimestampNs stall_ns = 2'000'000'000;   ///< camera.stall_timeout
    TimestampNs reopen_ns = 1'000'000'000;  ///< camera.reopen_interval
    int restart_after_stalls = 3;
    /// \brief What is wrong with these options (the first problem found), or nothing.
    Result<void> validate() const;
  };
  /// \brief What the capture thread does next.
  enum class Step {
    kRead,     ///< read a frame
    kWait,     ///< the device is away: wait until reopen_at() (waking now and then to stop)
    kReopen,   ///< reopen the lost device
    kRestart,  ///< close the stalled device and open it again
  };
  /// \brief What a read that timed out means.
  struct Timeout {
    bool stalled = false;  ///< no frame for stall_ns: the camera counts as lost
    bool restart = false;  ///< stalled for long: restart the device now (said once)
  };

  /// \brief A camera opened at \p now (or still awaited, when \p absent: reopened later).
  CameraWatch(Options options, TimestampNs now, bool absent = false);

  Step next(TimestampNs now) const;
  /// \brief When the next reopen is due (meaningful while away()).
  TimestampNs reopen_at() const { return reopen_at_; }
  /// \brief True while the device is lost, stalled for long, or not there yet.
  bool away() const { return away_; }

  /// \brief A frame arrived at \p now.
  void frame(TimestampNs now) { last_frame_ = now; }
  /// \brief A read found nothing by \p now.
  Timeout timed_out(TimestampNs now);
  /// \brief The device went away at \p now (unplugged, or any error but a timeout).
  void lost(TimestampNs now);
  /// \brief A reopen (or restart) succeeded at \p now.
  void reopened(TimestampNs now);
  /// \brief A reopen (or restart) failed at \p now: the next try is reopen_ns later.
  void reopen_failed(TimestampNs now);

 private:
  Options options_;
  TimestampNs last_frame_;
  TimestampNs reopen_at_ = 0;
  bool away_ = false;
  bool restart_ = false;
};

}  // namespace guise::runtime
