#include "core/frame.hpp"

#include <cassert>
#include <ctime>

namespace guise {

BufferPool::BufferPool(int width, int height, int cv_type, std::size_t count)
    : width_(width), height_(height) {
  slots_.reserve(count);
  free_.reserve(count);
  for (std::size_t i = 0; i < count; ++i) {
    auto slot = std::make_unique<Slot>();
    slot->mat.create(height, width, cv_type);
    slot->mat.setTo(cv::Scalar::all(0));
    slots_.push_back(std::move(slot));
    free_.push_back(count - 1 - i);
  }
}

std::optional<BufferPool::Ref> BufferPool::acquire() {
  std::lock_guard lock(mutex_);
  if (free_.empty()) return std::nullopt;
  const std::size_t index = free_.back();
  free_.pop_back();
  slots_[index]->refs.store(1);
  return Ref(this, index);
}

std::size_t BufferPool::available() const {
  std::lock_guard lock(mutex_);
  return free_.size();
}

void BufferPool::release(std::size_t index) {
  std::lock_guard lock(mutex_);
  assert(free_.size() < free_.capacity());
  free_.push_back(index);
}

BufferPool::Ref::Ref(const Ref& other) : pool_(other.pool_), index_(other.index_) {
  if (pool_) pool_->slots_[index_]->refs.fetch_add(1, std::memory_order_relaxed);
}

BufferPool::Ref::Ref(Ref&& other) noexcept : pool_(other.pool_), index_(other.index_) {
  other.pool_ = nullptr;
}

BufferPool::Ref& BufferPool::Ref::operator=(Ref other) noexcept {
  std::swap(pool_, other.pool_);
  std::swap(index_, other.index_);
  return *this;
}

BufferPool::Ref::~Ref() {
  if (pool_ && pool_->slots_[index_]->refs.fetch_sub(1, std::memory_order_acq_rel) == 1) {
    pool_->release(index_);
  }
}

}  // namespace guise
