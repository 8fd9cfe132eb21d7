#include "capture/frame_sync.h"

#include <fmt/format.h>

#include <algorithm>

namespace vbl::capture {

FrameSync::FrameSync(int sensors, std::uint64_t tolerance_ns, std::uint64_t modulus, int window)
    : sensors_(sensors),
      tolerance_ns_(tolerance_ns),
      modulus_(modulus),
      window_(std::max(1, window)),
      started_(std::size_t(sensors), false),
      ended_(std::size_t(sensors), false),
      last_raw_(std::size_t(sensors), 0),
      offset_(std::size_t(sensors), 0),
      first_(std::size_t(sensors), 0),
      newest_(std::size_t(sensors), -1) {}

std::int64_t FrameSync::Unwrap(int s, std::uint64_t raw) {
  const std::size_t k = std::size_t(s);
  if (!started_[k]) {
    started_[k] = true;
    last_raw_[k] = raw;
    return std::int64_t(raw);
  }
  if (modulus_ > 0) {
    if (raw < last_raw_[k] && last_raw_[k] - raw > modulus_ / 2) {
      offset_[k] += std::int64_t(modulus_);  // wrapped: 65535 -> 1
    } else if (raw > last_raw_[k] && raw - last_raw_[k] > modulus_ / 2) {
      return std::int64_t(raw) + offset_[k] - std::int64_t(modulus_);  // a late frame from before the wrap
    }
  }
  if (raw >= last_raw_[k] || (modulus_ > 0 && last_raw_[k] - raw > modulus_ / 2)) last_raw_[k] = raw;
  return std::int64_t(raw) + offset_[k];
}

FrameGroup FrameSync::Finish(FrameGroup g) const {
  std::vector<std::string> why;
  std::uint64_t lo = ~0ull, hi = 0;
  bool all = true;
  for (int s = 0; s < sensors_; ++s) {
    if (!g.present[std::size_t(s)]) {
      why.push_back(fmt::format("no frame from sensor {}", s));
      all = false;
      continue;
    }
    const SensorFrame& f = g.frames[std::size_t(s)];
    if (!f.complete) {
      why.push_back(fmt::format("sensor {}: incomplete buffer", s));
      all = false;
    }
    if (f.timestamp_ns) {
      lo = std::min(lo, f.timestamp_ns);
      hi = std::max(hi, f.timestamp_ns);
    }
  }
  if (all && tolerance_ns_ > 0 && hi > lo && hi - lo > tolerance_ns_) {
    why.push_back(fmt::format("timestamps {:.3f} ms apart (tolerance {:.3f} ms)", (hi - lo) * 1e-6, tolerance_ns_ * 1e-6));
    all = false;
  }
  g.complete = all;
  g.why = fmt::format("{}", fmt::join(why, "; "));
  return g;
}

std::vector<FrameGroup> FrameSync::Release(bool all) {
  std::vector<FrameGroup> out;
  while (!pending_.empty()) {
    auto it = pending_.begin();
    // Indices nobody delivered: missing groups too.
    while (next_release_ < it->first) {
      FrameGroup empty;
      empty.index = next_release_++;
      empty.frames.resize(std::size_t(sensors_));
      empty.present.assign(std::size_t(sensors_), false);
      out.push_back(Finish(std::move(empty)));
    }
    const FrameGroup& g = it->second;
    bool ready = all;
    if (!ready) {
      ready = true;
      for (int s = 0; s < sensors_; ++s)
        if (!g.present[std::size_t(s)] && !ended_[std::size_t(s)]) ready = false;
    }
    if (!ready) {
      for (int s = 0; s < sensors_; ++s)
        if (newest_[std::size_t(s)] >= g.index + window_) ready = true;
    }
    if (!ready) break;
    out.push_back(Finish(std::move(it->second)));
    pending_.erase(it);
    ++next_release_;
  }
  return out;
}

std::vector<FrameGroup> FrameSync::Push(SensorFrame frame) {
  const int s = frame.sensor;
  if (s < 0 || s >= sensors_) return {};
  const std::size_t k = std::size_t(s);
  // A damaged buffer's id may be garbage (a lost leader packet leaves it 0): it never anchors a
  // sensor nor moves its count on; it only marks a group already in reach as incomplete.
  if (!frame.complete && (newest_[k] < 0 || frame.frame_id == 0)) return {};
  std::int64_t u;
  if (frame.complete) {
    u = Unwrap(s, frame.frame_id);
  } else {
    const std::uint64_t keep_raw = last_raw_[k];
    const std::int64_t keep_offset = offset_[k];
    u = Unwrap(s, frame.frame_id);
    last_raw_[k] = keep_raw;
    offset_[k] = keep_offset;
  }
  if (newest_[k] < 0) first_[k] = u;  // this sensor's first frame: the rig starts on one trigger
  const std::int64_t g = u - first_[k];
  if (g < next_release_) return {};  // too late: its group was already released
  if (!frame.complete && g > newest_[k] + window_) return {};
  FrameGroup& group = pending_[g];
  if (group.frames.empty()) {
    group.index = g;
    group.frames.resize(std::size_t(sensors_));
    group.present.assign(std::size_t(sensors_), false);
  }
  group.frames[k] = std::move(frame);
  group.present[k] = true;
  newest_[k] = std::max(newest_[k], g);
  return Release(false);
}

std::int64_t FrameSync::Lead(int sensor) const {
  const std::size_t k = std::size_t(sensor);
  if (newest_[k] < 0) return 0;
  std::int64_t slowest = newest_[k];
  for (int s = 0; s < sensors_; ++s)
    if (!ended_[std::size_t(s)]) slowest = std::min(slowest, newest_[std::size_t(s)]);
  return newest_[k] - slowest;
}

std::vector<FrameGroup> FrameSync::EndOfStream(int sensor) {
  if (sensor >= 0 && sensor < sensors_) ended_[std::size_t(sensor)] = true;
  return Release(false);
}

std::vector<FrameGroup> FrameSync::Flush() { return Release(true); }

}  // namespace vbl::capture
