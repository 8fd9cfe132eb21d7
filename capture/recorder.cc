#include "capture/recorder.h"

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <spdlog/spdlog.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <filesystem>
#include <mutex>
#include <thread>

#include "capture/frame_source.h"
#include "core/atomic_file.h"
#include "core/calibration_files.h"
#include "core/error.h"
#include "core/exr_compression.h"
#include "core/exr_write.h"

namespace fs = std::filesystem;

namespace vbl::capture {
namespace {

// A bounded queue that never blocks the producer: TryPush refuses when full.
class GroupQueue {
 public:
  explicit GroupQueue(std::size_t capacity) : capacity_(capacity) {}
  bool TryPush(FrameGroup g) {
    {
      const std::lock_guard<std::mutex> lock(m_);
      if (q_.size() >= capacity_) return false;
      q_.push_back(std::move(g));
    }
    cv_.notify_one();
    return true;
  }
  bool Pop(FrameGroup* g) {  // false once closed and drained
    std::unique_lock<std::mutex> lock(m_);
    cv_.wait(lock, [&] { return closed_ || !q_.empty(); });
    if (q_.empty()) return false;
    *g = std::move(q_.front());
    q_.pop_front();
    return true;
  }
  void Close() {
    {
      const std::lock_guard<std::mutex> lock(m_);
      closed_ = true;
    }
    cv_.notify_all();
  }
  std::size_t size() {
    const std::lock_guard<std::mutex> lock(m_);
    return q_.size();
  }

 private:
  std::size_t capacity_;
  std::deque<FrameGroup> q_;
  std::mutex m_;
  std::condition_variable cv_;
  bool closed_ = false;
};

struct SensorStats {
  std::atomic<std::int64_t> frames{0}, incomplete{0};
  std::atomic<std::int64_t> sampled{0}, clipped{0}, dark{0};
};

// One recording: the sources, the grouping, the write queue and its writers, the status line
// and the report, each step a member.
class Recording {
 public:
  explicit Recording(const RecordOptions& o);
  RecordResult Run();

 private:
  void Release(std::vector<FrameGroup> groups);  // under sync_mutex_
  void WriteQueued();                              // a writer thread
  void Acquire(int k);                             // sensor k's acquisition thread
  void WaitInStep(const FrameSource& src, int k);
  void Lose(int k, FrameSource& src, const std::string& failure);
  void CountExposure(int k, const SensorFrame& f);
  void ReportStatus();                             // the status thread
  void WriteReport() const;

  const RecordOptions& o_;
  Imf::Compression compression_;  // (the members are made in this order)
  RigCalibration rig_;
  int n_;
  std::vector<std::unique_ptr<FrameSource>> sources_;
  FrameSync sync_;
  std::mutex sync_mutex_;
  GroupQueue queue_;
  RecordResult result_;
  std::mutex result_mutex_;
  std::atomic<std::int64_t> released_{0}, written_{0};
  std::atomic<bool> stop_{false};
  std::atomic<int> running_{0};
  std::vector<SensorStats> stats_;
  std::chrono::steady_clock::time_point start_;
  std::string write_error_;
  std::mutex error_mutex_;
  std::vector<std::string> open_errors_;
  std::vector<std::thread> teardown_;
  std::mutex teardown_mutex_;
};

// The options checked, the rig loaded, every source opened (naming the one that cannot be).
Imf::Compression LosslessCompression(const RecordOptions& o) {
  if (o.out.empty()) Fail("--out is required (the folder for the raw frames)");
  const Imf::Compression c = ParseCompression(o.compression);
  if (IsLossyCompression(c)) {
    Fail("record: --compression {} is lossy; raw frames are written losslessly ({})", o.compression,
         fmt::join(LosslessCompressionNames(), ", "));
  }
  return c;
}

Recording::Recording(const RecordOptions& o)
    : o_(o),
      compression_(LosslessCompression(o)),
      rig_(o.rig_calibration ? *o.rig_calibration : LoadRigCalibration(o.rig)),
      n_(int(rig_.sensors.size())),
      sync_(n_, std::uint64_t(o.tolerance_ms * 1e6)),
      queue_(std::size_t(std::max(1, o.queue_groups))),
      stats_(static_cast<std::size_t>(n_)),
      open_errors_(static_cast<std::size_t>(n_)) {
  for (int k = 0; k < n_; ++k) sources_.push_back(OpenSource(rig_, k, o.real_time));
  fs::create_directories(o.out);
  RemoveStaleTemporaries(o.out);
  start_ = std::chrono::steady_clock::now();
}

// Groups the sync released: each counted once, written (queued), dropped (complete, refused by
// the full queue) or incomplete. An incomplete group's good frames are written too (nothing a
// sensor delivered is thrown away); the merge sees the missing sensor and never merges it.
void Recording::Release(std::vector<FrameGroup> groups) {
  for (FrameGroup& g : groups) {
    if (o_.groups > 0 && released_ >= o_.groups) {
      stop_ = true;
      continue;
    }
    ++released_;
    const bool complete = g.complete;
    const std::int64_t index = g.index;
    std::string why = g.why;
    if (complete && o_.on_group) o_.on_group(g);  // the preview's copy, before the writers own it
    const bool queued = queue_.TryPush(std::move(g));
    if (!complete || !queued) {
      const std::lock_guard<std::mutex> lock(result_mutex_);
      if (!complete) {
        result_.incomplete.push_back({index, queued ? why : why + "; its frames dropped: the queue was full"});
        ++result_.summary.failed;
        if (o_.on_incomplete) o_.on_incomplete(index, result_.incomplete.back().second);
      } else {
        ++result_.dropped;
        if (o_.on_dropped) o_.on_dropped(index);
      }
    }
    if (o_.groups > 0 && released_ >= o_.groups) stop_ = true;
  }
}

// Every sensor's frame of each queued group, lossless UINT.
void Recording::WriteQueued() {
  FrameGroup g;
  while (queue_.Pop(&g)) {
    try {
      const int frame = o_.first_frame + int(g.index);
      for (int k = 0; k < n_; ++k) {
        const SensorFrame& f = g.frames[std::size_t(k)];
        if (!g.present[std::size_t(k)] || !f.complete || f.pixels.width() == 0) continue;
        Metadata m;
        m.stage = "capture-record";
        m.color_space = "raw";  // Bayer mosaics: data until demosaiced
        m.frames_per_second = rig_.fps;
        m.timecode_frame = frame;
        m.extra["vbl:sensor"] = rig_.sensors[std::size_t(k)].id;
        m.extra["vbl:colorspace"] = "camera-native";
        // The CFA and bit depth as the camera (or the replayed frame) states them, for the
        // merge to check against rig.json.
        if (!f.format.cfa.empty()) m.extra["vbl:cfa"] = f.format.cfa;
        if (f.format.bits > 0) m.extra["vbl:bits"] = std::to_string(f.format.bits);
        m.params = {{"frame_id", f.frame_id}, {"timestamp_ns", f.timestamp_ns}, {"source", sources_[std::size_t(k)]->description()}};
        WriteExrUint(fmt::format("{}/{}.{:04d}.exr", o_.out, rig_.sensors[std::size_t(k)].id, frame), f.pixels.view(), m,
                     compression_, {}, 0);  // each writer compresses on its own thread
      }
      if (g.complete) ++written_;
    } catch (const std::exception& e) {
      const std::lock_guard<std::mutex> lock(error_mutex_);
      if (write_error_.empty()) write_error_ = e.what();
      stop_ = true;
    }
  }
}

// A replay must not run ahead of the other sensors by a window of groups (at any rate:
// FrameSource::held_in_step), nor, at full speed, of the writers (it is not a camera: waiting
// loses nothing).
void Recording::WaitInStep(const FrameSource& src, int k) {
  while (src.held_in_step() && !stop_) {
    std::int64_t lead;
    {
      const std::lock_guard<std::mutex> lock(sync_mutex_);
      lead = sync_.Lead(k);
    }
    const std::size_t cap = std::size_t(std::max(1, o_.queue_groups));
    if (lead < sync_.window() - 1 && (!src.paced_by_reader() || queue_.size() < (cap > 2 ? cap - 2 : 1))) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
}

// Sensor k is gone: named, torn down on a thread of its own (a dead camera's registers block).
void Recording::Lose(int k, FrameSource& src, const std::string& failure) {
  const SensorCalibration& cal = rig_.sensors[std::size_t(k)];
  const std::string why = failure.empty() ? src.lost_reason() : failure;
  {
    const std::lock_guard<std::mutex> lock(result_mutex_);
    result_.lost.push_back(fmt::format("{} ({}): {}", cal.id, src.description(), why));
  }
  spdlog::error("sensor {} ({}) lost: {}; the other sensors keep recording", cal.id, src.description(), why);
  if (o_.on_lost) o_.on_lost(k, why);
  const std::lock_guard<std::mutex> tl(teardown_mutex_);
  teardown_.emplace_back([&src] {
    try {
      src.Stop();
    } catch (const std::exception& e) {
      spdlog::warn("{}: stopping after the loss: {}", src.description(), e.what());
    }
  });
}

// % clipped and below the noise floor, on every 7th pixel.
void Recording::CountExposure(int k, const SensorFrame& f) {
  const SensorCalibration& cal = rig_.sensors[std::size_t(k)];
  const double floor_dn = cal.black_level_dn + 3 * cal.read_noise_e * cal.gain_dn_per_e;
  SensorStats& st = stats_[std::size_t(k)];
  ++st.frames;
  if (!f.complete) ++st.incomplete;
  const auto& px = f.pixels.pixels();
  std::int64_t c = 0, d = 0, s = 0;
  for (std::size_t i = 0; i < px.size(); i += 7, ++s) {
    c += px[i] >= cal.saturation_dn;
    d += px[i] < floor_dn;
  }
  st.sampled += s;
  st.clipped += c;
  st.dark += d;
}

void Recording::Acquire(int k) {
  FrameSource& src = *sources_[std::size_t(k)];
  try {
    src.Start();
  } catch (const std::exception& e) {
    open_errors_[std::size_t(k)] = e.what();
    const std::lock_guard<std::mutex> lock(sync_mutex_);
    Release(sync_.EndOfStream(k));
    return;
  }
  while (!stop_) {
    WaitInStep(src, k);
    SensorFrame f;
    // Any failure of one source (a damaged replay frame, a dequeue error, a camera gone) is that
    // sensor's loss, not the take's: it is named, its frames so far are kept, and the other
    // sensors record to the end.
    std::string failure;
    bool got = false;
    try {
      got = src.Next(&f, 200);
    } catch (const std::exception& e) {
      failure = e.what();
    }
    if (!got) {
      const bool lost = src.lost() || !failure.empty();
      if (lost) Lose(k, src, failure);
      if (lost || src.ended()) break;
      continue;
    }
    spdlog::debug("sensor {}: frame id {} t {} {}", k, f.frame_id, f.timestamp_ns, f.complete ? "complete" : "incomplete");
    CountExposure(k, f);
    const std::lock_guard<std::mutex> lock(sync_mutex_);
    Release(sync_.Push(std::move(f)));
  }
  const std::lock_guard<std::mutex> lock(sync_mutex_);
  Release(sync_.EndOfStream(k));
}

// A status line every status_every_s until every acquisition thread is done; also the clock
// and the cancel flag.
void Recording::ReportStatus() {
  auto last = std::chrono::steady_clock::now();
  std::vector<std::int64_t> last_frames(static_cast<std::size_t>(n_), 0);
  while (running_ > 0) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    const auto now = std::chrono::steady_clock::now();
    const double elapsed = std::chrono::duration<double>(now - start_).count();
    if (o_.seconds > 0 && elapsed >= o_.seconds) stop_ = true;
    if (o_.cancel && *o_.cancel) stop_ = true;
    const double dt = std::chrono::duration<double>(now - last).count();
    if (dt < o_.status_every_s) continue;
    std::string line;
    for (int k = 0; k < n_; ++k) {
      SensorStats& st = stats_[std::size_t(k)];
      const double fps = (st.frames - last_frames[std::size_t(k)]) / dt;
      last_frames[std::size_t(k)] = st.frames;
      const double samples = std::max<std::int64_t>(1, st.sampled);
      line += fmt::format(" {} {:.1f} fps clip {:.1f}% dark {:.1f}%;", rig_.sensors[std::size_t(k)].id, fps,
                          100.0 * st.clipped / samples, 100.0 * st.dark / samples);
    }
    std::int64_t dropped;
    {
      const std::lock_guard<std::mutex> lock(result_mutex_);
      dropped = result_.dropped;
    }
    spdlog::info("record: {} groups, {} written, {} dropped, queue {};{}", released_.load(), written_.load(), dropped,
                 queue_.size(), line);
    last = now;
  }
}

// <out>/record.json: what was written, missing, dropped and lost.
void Recording::WriteReport() const {
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  nlohmann::json inc = nlohmann::json::array();
  for (const auto& [g, why] : result_.incomplete) inc.push_back({{"frame", o_.first_frame + g}, {"why", why}});
  nlohmann::json per_sensor = nlohmann::json::array();
  for (int k = 0; k < n_; ++k) {
    const SensorStats& st = stats_[std::size_t(k)];
    per_sensor.push_back({{"id", rig_.sensors[std::size_t(k)].id}, {"source", sources_[std::size_t(k)]->description()},
                          {"frames", st.frames.load()}, {"incomplete_buffers", st.incomplete.load()}});
  }
  WriteTextAtomically(fs::path(o_.out) / "record.json",
                      nlohmann::json{{"schema", "vbl.record/1"},
                                     {"written", result_.summary.written},
                                     {"compression", CompressionName(compression_)},
                                     {"incomplete", inc},
                                     {"dropped", result_.dropped},
                                     {"lost", result_.lost},
                                     {"sensors", per_sensor},
                                     {"seconds", seconds}}
                              .dump(2) + "\n");
}

RecordResult Recording::Run() {
  std::vector<std::thread> writers, acquire;
  for (int w = 0; w < std::max(1, o_.writers); ++w) writers.emplace_back([this] { WriteQueued(); });
  running_ = n_;
  for (int k = 0; k < n_; ++k) acquire.emplace_back([this, k] { Acquire(k); });
  std::thread status([this] { ReportStatus(); });
  for (auto& t : acquire) t.join();
  running_ = 0;
  status.join();
  {
    const std::lock_guard<std::mutex> lock(sync_mutex_);
    if (!(o_.groups > 0 && released_ >= o_.groups)) Release(sync_.Flush());
  }
  queue_.Close();
  for (auto& t : writers) t.join();
  for (auto& t : teardown_) t.join();
  for (int k = 0; k < n_; ++k)
    if (!open_errors_[std::size_t(k)].empty()) Fail("{}", open_errors_[std::size_t(k)]);
  if (!write_error_.empty()) Fail("{}", write_error_);
  result_.summary.written = written_;
  WriteReport();
  sources_.clear();
  return result_;
}

}  // namespace

RecordResult RunRecord(const RecordOptions& o) { return Recording(o).Run(); }

}  // namespace vbl::capture
