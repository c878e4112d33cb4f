#pragma once

#include <chrono>
#include <condition_variable>
#include <mutex>
#include <optional>

namespace guise::runtime {

/// \brief A hand-over slot between two threads that holds at most one value: the latest.
///
/// put() replaces an untaken value (the caller counts it as dropped) and never blocks on
/// the consumer; nothing queues behind a slow stage.
template <typename T>
class LatestSlot {
 public:
  /// \return true if an untaken value was replaced (dropped).
  bool put(T value) {
    bool replaced;
    {
      std::lock_guard lock(mutex_);
      replaced = value_.has_value();
      value_ = std::move(value);
    }
    cv_.notify_one();
    return replaced;
  }

  /// \brief Takes the value, waiting up to \p timeout for one. A taken value counts as
  /// held until done() is called (see clear_and_wait_idle()).
  std::optional<T> take(std::chrono::milliseconds timeout) {
    std::unique_lock lock(mutex_);
    cv_.wait_for(lock, timeout, [&] { return value_.has_value() || woken_; });
    woken_ = false;
    std::optional<T> out = std::move(value_);
    value_.reset();
    if (out) held_ = true;
    return out;
  }

  /// \brief The consumer no longer holds what it took.
  void done() {
    {
      std::lock_guard lock(mutex_);
      held_ = false;
    }
    cv_.notify_all();
  }

  /// \brief Drops an untaken value and waits until the consumer holds nothing (so the
  /// producer may free what values point into), or until \p give_up() is true.
  template <typename Pred>
  void clear_and_wait_idle(Pred give_up) {
    std::unique_lock lock(mutex_);
    value_.reset();
    while (held_ && !give_up()) cv_.wait_for(lock, std::chrono::milliseconds(20));
  }

  /// \brief A copy of the value, leaving it in place (for "send the last frame again").
  std::optional<T> peek() const {
    std::lock_guard lock(mutex_);
    return value_;
  }

  void clear() {
    std::lock_guard lock(mutex_);
    value_.reset();
  }

  /// \brief Wakes a waiting take() without a value (shutdown).
  void wake() {
    {
      std::lock_guard lock(mutex_);
      woken_ = true;
    }
    cv_.notify_all();
  }

 private:
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::optional<T> value_;
  bool woken_ = false;
  bool held_ = false;
};

}  // namespace guise::runtime
