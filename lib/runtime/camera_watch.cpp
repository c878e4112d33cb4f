#include "runtime/camera_watch.hpp"

#include "core/option_check.hpp"

namespace guise::runtime {

CameraWatch::CameraWatch(Options options, TimestampNs now, bool absent)
    : options_(options), last_frame_(now) {
  if (absent) lost(now);
}

CameraWatch::Step CameraWatch::next(TimestampNs now) const {
  if (!away_) return Step::kRead;
  if (now < reopen_at_) return Step::kWait;
  return restart_ ? Step::kRestart : Step::kReopen;
}

CameraWatch::Timeout CameraWatch::timed_out(TimestampNs now) {
  Timeout t;
  const TimestampNs silent = now - last_frame_;
  t.stalled = silent > options_.stall_ns;
  if (silent > options_.restart_after_stalls * options_.stall_ns) {
    t.restart = true;
    away_ = true;
    restart_ = true;
    reopen_at_ = now;
  }
  return t;
}

void CameraWatch::lost(TimestampNs now) {
  away_ = true;
  restart_ = false;
  reopen_at_ = now + options_.reopen_ns;
}

void CameraWatch::reopened(TimestampNs now) {
  away_ = false;
  restart_ = false;
  last_frame_ = now;
}

void CameraWatch::reopen_failed(TimestampNs now) { reopen_at_ = now + options_.reopen_ns; }

Result<void> CameraWatch::Options::validate() const {
  return OptionCheck("camera watch options")
      .above("stall_ns", stall_ns, 0)
      .at_least("reopen_ns", reopen_ns, 0)
      .at_least("restart_after_stalls", restart_after_stalls, 1)
      .result();
}

}  // namespace guise::runtime
