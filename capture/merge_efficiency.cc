#include "capture/merge_efficiency.h"

#include "core/error.h"

namespace vbl::capture {
namespace {

struct Spread {
  std::array<double, 3> mean{}, variance{};
  bool any_clipped = false;
};

// Mean and variance about the truth per channel; a clipped estimate (the sentinel) marks the
// sensor as without an estimate at this level.
Spread Measure(const ImageF& img, const std::array<double, 3>& truth, int border, float clipped_value) {
  Spread s;
  std::array<double, 3> sum{}, sq{};
  std::int64_t n = 0;
  for (int y = border; y < img.height() - border; ++y)
    for (int x = border; x < img.width() - border; ++x) {
      for (int c = 0; c < 3; ++c) {
        const double v = img(x, y, c);
        if (v == clipped_value) s.any_clipped = true;
        sum[std::size_t(c)] += v;
        sq[std::size_t(c)] += (v - truth[std::size_t(c)]) * (v - truth[std::size_t(c)]);
      }
      ++n;
    }
  if (n == 0) Fail("merge efficiency: no pixels {} px inside a {}x{} frame", border, img.width(), img.height());
  for (std::size_t c = 0; c < 3; ++c) s.mean[c] = sum[c] / double(n), s.variance[c] = sq[c] / double(n);
  return s;
}

}  // namespace

MergeEfficiency MeasureMergeEfficiency(const RigCalibration& rig, MergeSettings settings,
                                       const std::vector<const ImageU32*>& flat, const std::array<double, 3>& truth,
                                       int border) {
  MergeEfficiency e;
  double largest = 0;
  for (const auto& s : rig.sensors) largest = std::max(largest, SampleTable(s, rig.bits).max_estimate());
  const float sentinel = float(largest);
  ImageF merged;
  HdrMerger(rig, settings).Merge(flat, &merged, nullptr);
  const Spread all = Measure(merged, truth, border, sentinel);
  std::array<double, 3> inverse{};
  for (std::size_t k = 0; k < rig.sensors.size(); ++k) {
    RigCalibration alone = rig;
    alone.sensors = {rig.sensors[k]};
    ImageF one;
    HdrMerger(alone, settings).Merge({flat[k]}, &one, nullptr);
    // Alone, its clipped pixels carry its own largest estimate.
    const Spread s = Measure(one, truth, border, float(SampleTable(rig.sensors[k], rig.bits).max_estimate()));
    if (s.any_clipped) continue;
    ++e.sensors_used;
    for (std::size_t c = 0; c < 3; ++c) inverse[c] += 1 / s.variance[c];
  }
  for (std::size_t c = 0; c < 3; ++c) {
    e.variance[c] = all.variance[c];
    e.bound[c] = inverse[c] > 0 ? 1 / inverse[c] : 0;
    e.ratio[c] = e.bound[c] > 0 ? e.variance[c] / e.bound[c] : 0;
    e.relative_bias[c] = truth[c] != 0 ? all.mean[c] / truth[c] - 1 : 0;
  }
  return e;
}

}  // namespace vbl::capture
