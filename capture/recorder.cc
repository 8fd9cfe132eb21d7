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

}  // namespace

RecordResult RunRecord(const RecordOptions& o) {
  if (o.out.empty()) Fail("--out is required (the folder for the raw frames)");
  const Imf::Compression compression = ParseCompression(o.compression);
  if (IsLossyCompression(compression)) {
    Fail("record: --compression {} is lossy; raw frames are written losslessly ({})", o.compression,
         fmt::join(LosslessCompressionNames(), ", "));
  }
  const RigCalibration rig = o.rig_calibration ? *o.rig_calibration : LoadRigCalibration(o.rig);
  const int n = int(rig.sensors.size());
  std::vector<std::unique_ptr<FrameSource>> sources;
  for (int k = 0; k < n; ++k) sources.push_back(OpenSource(rig, k, o.real_time));
  fs::create_directories(o.out);
  RemoveStaleTemporaries(o.out);

  FrameSync sync(n, std::uint64_t(o.tolerance_ms * 1e6));
  std::mutex sync_mutex;
  GroupQueue queue(std::size_t(std::max(1, o.queue_groups)));
  RecordResult result;
  std::mutex result_mutex;
  std::atomic<std::int64_t> released{0};
  std::atomic<bool> stop{false};
  std::vector<SensorStats> stats(static_cast<std::size_t>(n));
  const auto start = std::chrono::steady_clock::now();

  auto handle = [&](std::vector<FrameGroup> groups) {  // under sync_mutex
    for (FrameGroup& g : groups) {
      if (o.groups > 0 && released >= o.groups) {
        stop = true;
        continue;
      }
      ++released;
      // An incomplete group's good frames are written too (nothing a sensor delivered is thrown
      // away); the merge sees the missing sensor and never merges the group. Each group is
      // counted once: written, dropped (complete, refused by the full queue) or incomplete.
      const bool complete = g.complete;
      const std::int64_t index = g.index;
      std::string why = g.why;
      if (complete && o.on_group) o.on_group(g);  // the preview's copy, before the writers own it
      const bool queued = queue.TryPush(std::move(g));
      if (!complete || !queued) {
        const std::lock_guard<std::mutex> lock(result_mutex);
        if (!complete) {
          result.incomplete.push_back({index, queued ? why : why + "; its frames dropped: the queue was full"});
          ++result.summary.failed;
        } else {
          ++result.dropped;
        }
      }
      if (o.groups > 0 && released >= o.groups) stop = true;
    }
  };

  // Writers: every sensor's frame of a group, lossless UINT.
  std::vector<std::thread> writers;
  std::atomic<std::int64_t> written{0};
  std::mutex error_mutex;
  std::string write_error;
  for (int w = 0; w < std::max(1, o.writers); ++w) {
    writers.emplace_back([&] {
      FrameGroup g;
      while (queue.Pop(&g)) {
        try {
          const int frame = o.first_frame + int(g.index);
          for (int k = 0; k < n; ++k) {
            const SensorFrame& f = g.frames[std::size_t(k)];
            if (!g.present[std::size_t(k)] || !f.complete || f.pixels.width() == 0) continue;
            Metadata m;
            m.stage = "capture-record";
            m.color_space = "raw";  // Bayer mosaics: data until demosaiced
            m.frames_per_second = rig.fps;
            m.timecode_frame = frame;
            m.extra["vbl:sensor"] = rig.sensors[std::size_t(k)].id;
            m.extra["vbl:colorspace"] = "camera-native";
            // The CFA and bit depth as the camera (or the replayed frame) states them, for the
            // merge to check against rig.json.
            if (!f.format.cfa.empty()) m.extra["vbl:cfa"] = f.format.cfa;
            if (f.format.bits > 0) m.extra["vbl:bits"] = std::to_string(f.format.bits);
            m.params = {{"frame_id", f.frame_id}, {"timestamp_ns", f.timestamp_ns}, {"source", sources[std::size_t(k)]->description()}};
            WriteExrUint(fmt::format("{}/{}.{:04d}.exr", o.out, rig.sensors[std::size_t(k)].id, frame), f.pixels.view(), m,
                         compression, {}, 0);  // each writer compresses on its own thread
          }
          if (g.complete) ++written;
        } catch (const std::exception& e) {
          const std::lock_guard<std::mutex> lock(error_mutex);
          if (write_error.empty()) write_error = e.what();
          stop = true;
        }
      }
    });
  }

  // Acquisition: one thread per sensor; a lost camera is torn down on a thread of its own.
  std::vector<std::thread> acquire, teardown;
  std::mutex teardown_mutex;
  std::vector<std::string> open_errors(static_cast<std::size_t>(n));
  for (int k = 0; k < n; ++k) {
    acquire.emplace_back([&, k] {
      FrameSource& src = *sources[std::size_t(k)];
      const SensorCalibration& cal = rig.sensors[std::size_t(k)];
      const double floor_dn = cal.black_level_dn + 3 * cal.read_noise_e * cal.gain_dn_per_e;
      try {
        src.Start();
      } catch (const std::exception& e) {
        open_errors[std::size_t(k)] = e.what();
        const std::lock_guard<std::mutex> lock(sync_mutex);
        handle(sync.EndOfStream(k));
        return;
      }
      while (!stop) {
        // A replay must not run ahead of the other sensors by a window of groups (at any rate:
        // FrameSource::held_in_step), nor, at full speed, of the writers (it is not a camera:
        // waiting loses nothing).
        while (src.held_in_step() && !stop) {
          std::int64_t lead;
          {
            const std::lock_guard<std::mutex> lock(sync_mutex);
            lead = sync.Lead(k);
          }
          const std::size_t cap = std::size_t(std::max(1, o.queue_groups));
          if (lead < sync.window() - 1 && (!src.paced_by_reader() || queue.size() < (cap > 2 ? cap - 2 : 1))) break;
          std::this_thread::sleep_for(std::chrono::milliseconds(1));
        }
        SensorFrame f;
        // Any failure of one source (a damaged replay frame, a dequeue error, a camera gone) is
        // that sensor's loss, not the take's: it is named, its frames so far are kept, and the
        // other sensors record to the end.
        std::string failure;
        bool got = false;
        try {
          got = src.Next(&f, 200);
        } catch (const std::exception& e) {
          failure = e.what();
        }
        if (!got) {
          const bool lost = src.lost() || !failure.empty();
          if (lost) {
            const std::string why = failure.empty() ? src.lost_reason() : failure;
            {
              const std::lock_guard<std::mutex> lock(result_mutex);
              result.lost.push_back(fmt::format("{} ({}): {}", cal.id, src.description(), why));
            }
            spdlog::error("sensor {} ({}) lost: {}; the other sensors keep recording", cal.id, src.description(), why);
            if (o.on_lost) o.on_lost(k, why);
            const std::lock_guard<std::mutex> tl(teardown_mutex);
            teardown.emplace_back([&src] {
              try {
                src.Stop();
              } catch (const std::exception& e) {
                spdlog::warn("{}: stopping after the loss: {}", src.description(), e.what());
              }
            });
          }
          if (lost || src.ended()) {
            const std::lock_guard<std::mutex> lock(sync_mutex);
            handle(sync.EndOfStream(k));
            return;
          }
          continue;
        }
        spdlog::debug("sensor {}: frame id {} t {} {}", k, f.frame_id, f.timestamp_ns, f.complete ? "complete" : "incomplete");
        SensorStats& st = stats[std::size_t(k)];
        ++st.frames;
        if (!f.complete) ++st.incomplete;
        // % clipped and below the noise floor, on every 7th pixel.
        const auto& px = f.pixels.pixels();
        std::int64_t c = 0, d = 0, s = 0;
        for (std::size_t i = 0; i < px.size(); i += 7, ++s) {
          c += px[i] >= cal.saturation_dn;
          d += px[i] < floor_dn;
        }
        st.sampled += s;
        st.clipped += c;
        st.dark += d;
        const std::lock_guard<std::mutex> lock(sync_mutex);
        handle(sync.Push(std::move(f)));
      }
      const std::lock_guard<std::mutex> lock(sync_mutex);
      handle(sync.EndOfStream(k));
    });
  }

  // Status line until every acquisition thread is done (or the time is up).
  std::atomic<int> running{n};
  std::thread status([&] {
    auto last = std::chrono::steady_clock::now();
    std::vector<std::int64_t> last_frames(static_cast<std::size_t>(n), 0);
    while (running > 0) {
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      const auto now = std::chrono::steady_clock::now();
      const double elapsed = std::chrono::duration<double>(now - start).count();
      if (o.seconds > 0 && elapsed >= o.seconds) stop = true;
      if (o.cancel && *o.cancel) stop = true;
      const double dt = std::chrono::duration<double>(now - last).count();
      if (dt < o.status_every_s) continue;
      std::string line;
      for (int k = 0; k < n; ++k) {
        SensorStats& st = stats[std::size_t(k)];
        const double fps = (st.frames - last_frames[std::size_t(k)]) / dt;
        last_frames[std::size_t(k)] = st.frames;
        const double samples = std::max<std::int64_t>(1, st.sampled);
        line += fmt::format(" {} {:.1f} fps clip {:.1f}% dark {:.1f}%;", rig.sensors[std::size_t(k)].id, fps,
                            100.0 * st.clipped / samples, 100.0 * st.dark / samples);
      }
      std::int64_t dropped;
      {
        const std::lock_guard<std::mutex> lock(result_mutex);
        dropped = result.dropped;
      }
      spdlog::info("record: {} groups, {} written, {} dropped, queue {};{}", released.load(), written.load(), dropped,
                   queue.size(), line);
      last = now;
    }
  });
  for (auto& t : acquire) t.join();
  running = 0;
  status.join();
  {
    const std::lock_guard<std::mutex> lock(sync_mutex);
    if (!(o.groups > 0 && released >= o.groups)) handle(sync.Flush());
  }
  queue.Close();
  for (auto& t : writers) t.join();
  for (auto& t : teardown) t.join();
  for (int k = 0; k < n; ++k)
    if (!open_errors[std::size_t(k)].empty()) Fail("{}", open_errors[std::size_t(k)]);
  if (!write_error.empty()) Fail("{}", write_error);

  result.summary.written = written;
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  nlohmann::json inc = nlohmann::json::array();
  for (const auto& [g, why] : result.incomplete) inc.push_back({{"frame", o.first_frame + g}, {"why", why}});
  nlohmann::json per_sensor = nlohmann::json::array();
  for (int k = 0; k < n; ++k) {
    const SensorStats& st = stats[std::size_t(k)];
    per_sensor.push_back({{"id", rig.sensors[std::size_t(k)].id}, {"source", sources[std::size_t(k)]->description()},
                          {"frames", st.frames.load()}, {"incomplete_buffers", st.incomplete.load()}});
  }
  WriteTextAtomically(fs::path(o.out) / "record.json",
                      nlohmann::json{{"schema", "vbl.record/1"},
                                     {"written", result.summary.written},
                                     {"compression", CompressionName(compression)},
                                     {"incomplete", inc},
                                     {"dropped", result.dropped},
                                     {"lost", result.lost},
                                     {"sensors", per_sensor},
                                     {"seconds", seconds}}
                              .dump(2) + "\n");
  sources.clear();
  return result;
}

}  // namespace vbl::capture
