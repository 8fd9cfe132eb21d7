#include "live/live_stats.h"

#include <algorithm>
#include <cmath>

namespace vbl::live {
namespace {

constexpr std::size_t kLatencyWindow = 300;
constexpr double kRateWindowS = 2.0;

double RateOver(std::deque<std::chrono::steady_clock::time_point>& times) {
  const auto now = std::chrono::steady_clock::now();
  while (!times.empty() && std::chrono::duration<double>(now - times.front()).count() > kRateWindowS) times.pop_front();
  if (times.size() < 2) return 0;
  const double span = std::chrono::duration<double>(times.back() - times.front()).count();
  return span > 0 ? double(times.size() - 1) / span : 0;
}

}  // namespace

ExposureStats MeasureExposure(ImageView<const std::uint32_t> raw, const SensorCalibration& sensor, int bits) {
  ExposureStats e;
  e.histogram.assign(kHistogramBins, 0.0);
  // Below the noise floor: a signal under one read-noise sigma above black.
  const double floor = sensor.black_level_dn + std::max(1.0, sensor.read_noise_e * sensor.gain_dn_per_e);
  std::int64_t n = 0, clipped = 0, dark = 0;
  const double bins_per_bit = double(kHistogramBins) / std::max(1, bits);
  for (int y = 0; y < raw.height(); y += 7)
    for (int x = y % 7; x < raw.width(); x += 7) {
      const std::uint32_t v = raw.Pixel(x, y)[0];
      ++n;
      clipped += double(v) >= sensor.saturation_dn;
      dark += double(v) < floor;
      const int bin = v == 0 ? 0 : std::min(kHistogramBins - 1, int(std::log2(double(v)) * bins_per_bit));
      e.histogram[std::size_t(bin)] += 1;
    }
  if (n > 0) {
    e.clipped_pct = 100.0 * double(clipped) / double(n);
    e.below_floor_pct = 100.0 * double(dark) / double(n);
    for (double& h : e.histogram) h /= double(n);
  }
  return e;
}

std::pair<double, double> Percentiles50And95(std::vector<double> v) {
  if (v.empty()) return {0, 0};
  std::sort(v.begin(), v.end());
  auto rank = [&](double p) {  // nearest rank
    const std::size_t i = std::size_t(std::ceil(p * double(v.size())));
    return v[std::min(v.size() - 1, i == 0 ? 0 : i - 1)];
  };
  return {rank(0.5), rank(0.95)};
}

LiveStats::LiveStats(const RigCalibration& rig) {
  for (const SensorCalibration& s : rig.sensors) sensors_.push_back(Sensor{s.id, 0, {}, {}, false, {}});
}

void LiveStats::SensorFrame(int sensor, const ExposureStats& exposure) {
  std::lock_guard<std::mutex> lock(mutex_);
  Sensor& s = sensors_.at(std::size_t(sensor));
  ++s.frames;
  s.recent.push_back(std::chrono::steady_clock::now());
  s.last = exposure;
}

void LiveStats::SensorLost(int sensor, const std::string& why) {
  std::lock_guard<std::mutex> lock(mutex_);
  sensors_.at(std::size_t(sensor)).lost = true;
  sensors_.at(std::size_t(sensor)).why = why;
}

void LiveStats::GroupIncomplete() {
  std::lock_guard<std::mutex> lock(mutex_);
  ++incomplete_;
}

void LiveStats::RecordDrop() {
  std::lock_guard<std::mutex> lock(mutex_);
  ++record_drops_;
}

void LiveStats::StageTime(const std::string& stage, double ms) {
  std::lock_guard<std::mutex> lock(mutex_);
  for (auto& [name, value] : stage_ms_)
    if (name == stage) {
      value = 0.8 * value + 0.2 * ms;  // smoothed over the last few frames
      return;
    }
  stage_ms_.emplace_back(stage, ms);
}

void LiveStats::Composite(double latency_ms, std::int64_t frame) {
  std::lock_guard<std::mutex> lock(mutex_);
  ++composites_;
  last_frame_ = frame;
  latencies_.push_back(latency_ms);
  if (latencies_.size() > kLatencyWindow) latencies_.pop_front();
  composite_times_.push_back(std::chrono::steady_clock::now());
}

void LiveStats::SetBall(double cx, double cy, double radius, bool found) {
  std::lock_guard<std::mutex> lock(mutex_);
  ball_cx_ = cx, ball_cy_ = cy, ball_radius_ = radius, ball_found_ = found;
}

std::int64_t LiveStats::composites() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return composites_;
}

nlohmann::json LiveStats::Json() const {
  std::lock_guard<std::mutex> lock(mutex_);
  nlohmann::json sensors = nlohmann::json::array();
  for (const Sensor& s : sensors_) {
    auto recent = s.recent;
    sensors.push_back({{"id", s.id},
                       {"frames", s.frames},
                       {"fps", RateOver(recent)},
                       {"clipped_pct", s.last.clipped_pct},
                       {"below_floor_pct", s.last.below_floor_pct},
                       {"histogram", s.last.histogram},
                       {"lost", s.lost},
                       {"lost_reason", s.why}});
  }
  nlohmann::json stages = nlohmann::json::object();
  double total = 0;
  for (const auto& [name, ms] : stage_ms_) total += ms;
  for (const auto& [name, ms] : stage_ms_) stages[name] = {{"ms", ms}, {"share", total > 0 ? ms / total : 0}};
  auto times = composite_times_;
  const auto [p50, p95] = Percentiles50And95(std::vector<double>(latencies_.begin(), latencies_.end()));
  return {{"uptime_s", std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count()},
          {"composites", composites_},
          {"frame", last_frame_},
          {"fps", RateOver(times)},
          {"latency_p50_ms", p50},
          {"latency_p95_ms", p95},
          {"preview_drops", preview_drops_},
          {"record_drops", record_drops_},
          {"incomplete_groups", incomplete_},
          {"ball", {{"found", ball_found_}, {"cx", ball_cx_}, {"cy", ball_cy_}, {"radius", ball_radius_}}},
          {"stages", stages},
          {"sensors", sensors}};
}

}  // namespace vbl::live
