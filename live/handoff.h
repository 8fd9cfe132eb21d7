// A hand-off between two pipeline stages of vbl live: one slot, the newest item wins. A producer
// never waits (the cameras and the recorder must not): an item the consumer had not taken yet is
// replaced and counted as dropped. In `lossless` mode (tests, benchmarks of the whole chain) the
// producer waits for the slot instead, so every frame goes through.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <optional>

namespace vbl::live {

template <class T>
class Handoff {
 public:
  explicit Handoff(bool lossless = false) : lossless_(lossless) {}

  // Puts an item; false when the hand-off is closed.
  bool Put(T item) {
    std::unique_lock<std::mutex> lock(mutex_);
    if (lossless_) taken_.wait(lock, [&] { return !item_ || closed_; });
    if (closed_) return false;
    if (item_) ++dropped_;
    item_ = std::move(item);
    ready_.notify_one();
    return true;
  }
  // Takes the newest item, waiting up to `timeout`; none on a timeout or once closed and empty.
  std::optional<T> Take(std::chrono::milliseconds timeout) {
    std::unique_lock<std::mutex> lock(mutex_);
    ready_.wait_for(lock, timeout, [&] { return item_.has_value() || closed_; });
    std::optional<T> out = std::move(item_);
    item_.reset();
    taken_.notify_one();
    return out;
  }
  // No more items: waiting producers and consumers return.
  void Close() {
    std::lock_guard<std::mutex> lock(mutex_);
    closed_ = true;
    ready_.notify_all();
    taken_.notify_all();
  }
  bool closed() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return closed_ && !item_;
  }
  std::int64_t dropped() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return dropped_;
  }

 private:
  bool lossless_;
  mutable std::mutex mutex_;
  std::condition_variable ready_, taken_;
  std::optional<T> item_;
  bool closed_ = false;
  std::int64_t dropped_ = 0;
};

}  // namespace vbl::live
