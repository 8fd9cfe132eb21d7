// What vbl live measures while the take runs, for the monitor page and its JSON endpoint:
// per sensor its frame rate, the share of clipped samples and of samples below the noise floor
// with a histogram of the raw values (log2 bins), and whether it is lost; per stage its time a
// frame; end to end, each composite's latency (the frame group's arrival to the composite
// ready) as median and 95th percentile over the last frames; frames dropped by the preview.
#pragma once

#include <chrono>
#include <cstdint>
#include <deque>
#include <mutex>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/calibration_files.h"
#include "core/image.h"

namespace vbl::live {

inline constexpr int kHistogramBins = 32;  // log2 of the raw value, 0 .. the rig's bit depth

// One raw frame's exposure statistics (a sample of every 7th pixel: cheap beside the merge).
struct ExposureStats {
  double clipped_pct = 0, below_floor_pct = 0;
  std::vector<double> histogram;  // fractions of samples per bin
};
ExposureStats MeasureExposure(ImageView<const std::uint32_t> raw, const SensorCalibration& sensor, int bits);

class LiveStats {
 public:
  explicit LiveStats(const RigCalibration& rig);

  void SensorFrame(int sensor, const ExposureStats& exposure);
  void SensorLost(int sensor, const std::string& why);
  void GroupIncomplete();
  void RecordDrop();  // a complete group the recorder's full queue refused (with --record)
  void StageTime(const std::string& stage, double ms);
  void Composite(double latency_ms, std::int64_t frame);
  void SetDrops(std::int64_t preview_drops) {
    std::lock_guard<std::mutex> lock(mutex_);
    preview_drops_ = preview_drops;
  }
  void SetBall(double cx, double cy, double radius, bool found);

  std::int64_t composites() const;
  // The documented JSON (README, "vbl live"): see live_stats.cc.
  nlohmann::json Json() const;

 private:
  struct Sensor {
    std::string id;
    std::int64_t frames = 0;
    std::deque<std::chrono::steady_clock::time_point> recent;  // for the frame rate
    ExposureStats last;
    bool lost = false;
    std::string why;
  };
  mutable std::mutex mutex_;
  std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
  std::vector<Sensor> sensors_;
  std::int64_t incomplete_ = 0, composites_ = 0, last_frame_ = 0, preview_drops_ = 0, record_drops_ = 0;
  std::deque<double> latencies_;  // the last kLatencyWindow, ms
  std::deque<std::chrono::steady_clock::time_point> composite_times_;
  std::vector<std::pair<std::string, double>> stage_ms_;  // smoothed
  double ball_cx_ = 0, ball_cy_ = 0, ball_radius_ = 0;
  bool ball_found_ = false;
};

// The median and the 95th percentile of `values` (nearest rank); 0 for none.
std::pair<double, double> Percentiles50And95(std::vector<double> values);

}  // namespace vbl::live
