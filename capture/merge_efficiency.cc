#include "capture/merge_efficiency.h"

#include "core/error.h"

namespace vbl::capture {
namespace {

struct Spread {
  std::array<double, 3> mean{}, variance{};
  bool any_clipped = false;
};

// Mean and variance about the truth per channel, `border` px inside the frame; a pixel holding
// `clipped_value` (what the merge writes where no sensor measured) marks the frame as without an
// estimate there. (MergeStats' count would not do: it also counts the border pixels a shifted
// sensor does not cover.)
Spread Measure(const ImageF& img, const std::array<double, 3>& truth, int border, float clipped_value) {
  Spread s;
  std::array<double, 3> sum{}, sq{};
  std::int64_t n = 0;
  for (int y = border; y < img.height() - border; ++y)
    for (int x = border; x < img.width() - border; ++x) {
      for (std::size_t c = 0; c < 3; ++c) {
        const double v = img(x, y, int(c));
        if (v == clipped_value) s.any_clipped = true;
        sum[c] += v;
        sq[c] += (v - truth[c]) * (v - truth[c]);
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
  ImageF merged;
  const HdrMerger all_sensors(rig, settings);
  all_sensors.Merge(flat, &merged, nullptr);
  const Spread all = Measure(merged, truth, border, all_sensors.clipped_value());
  std::array<double, 3> inverse{};
  for (std::size_t k = 0; k < rig.sensors.size(); ++k) {
    RigCalibration alone = rig;
    alone.sensors = {rig.sensors[k]};
    ImageF one;
    const HdrMerger merger(alone, settings);
    merger.Merge({flat[k]}, &one, nullptr);
    const Spread s = Measure(one, truth, border, merger.clipped_value());
    if (s.any_clipped) continue;  // clipped at this level: no estimate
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
