#include "capture/hdr_merge.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>

#include "capture/merge_kernels.h"
#include "core/bayer.h"
#include "core/error.h"
#include "core/simd.h"

namespace vbl::capture {
namespace {

struct SensorInTile {
  bool covers = false;
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;  // the sensor pixels the tile reads
  std::uint32_t lo = 0, hi = 0;         // their smallest and largest raw value
};

// The smallest and largest of row[0 .. n) folded into *lo, *hi; compiled for AVX2 and AVX-512
// too (chosen at load time: the baseline x86-64 has no unsigned vector min).
[[gnu::target_clones("default", "arch=x86-64-v3", "arch=x86-64-v4")]] void RowMinMax(const std::uint32_t* row, int n,
                                                                                   std::uint32_t* lo,
                                                                                   std::uint32_t* hi) {
  std::uint32_t l = *lo, h = *hi;
  for (int x = 0; x < n; ++x) l = std::min(l, row[x]), h = std::max(h, row[x]);
  *lo = l, *hi = h;
}

// What a sensor sees of a tile: the sensor pixels the tile can read (its corners through the
// inverse homography, widened by the largest window, 3 px), scanned for the smallest and
// largest value.
SensorInTile Classify(const HdrMerger::Sensor& s, int x0, int y0, int x1, int y1) {
  double lo_x = 1e300, lo_y = 1e300, hi_x = -1e300, hi_y = -1e300;
  for (const auto& [x, y] : {std::pair{x0, y0}, {x1, y0}, {x0, y1}, {x1, y1}}) {
    const Point2 p = ApplyHomography(s.to_sensor, x, y);
    lo_x = std::min(lo_x, p.x), lo_y = std::min(lo_y, p.y), hi_x = std::max(hi_x, p.x), hi_y = std::max(hi_y, p.y);
  }
  const int sx0 = std::max(0, int(std::floor(lo_x)) - 3), sy0 = std::max(0, int(std::floor(lo_y)) - 3);
  const int sx1 = std::min(s.width, int(std::ceil(hi_x)) + 3), sy1 = std::min(s.height, int(std::ceil(hi_y)) + 3);
  SensorInTile r;
  if (sx0 >= sx1 || sy0 >= sy1) return r;
  r.covers = true;
  r.x0 = sx0, r.y0 = sy0, r.x1 = sx1, r.y1 = sy1;
  r.lo = ~0u, r.hi = 0;
  for (int y = sy0; y < sy1; ++y) RowMinMax(s.raw + std::size_t(y) * s.width + sx0, sx1 - sx0, &r.lo, &r.hi);
  return r;
}

// d(reference) / d(sensor) at the sensor point under the reference point (x, y), by central
// differences of the forward map (a homography is smooth; 0.5 px steps are exact to ~1e-9).
void LocalJacobian(const Mat3& to_reference, const Mat3& to_sensor, double x, double y, double j[2][2]) {
  const Point2 s = ApplyHomography(to_sensor, x, y);
  const Point2 px = ApplyHomography(to_reference, s.x + 0.5, s.y), mx = ApplyHomography(to_reference, s.x - 0.5, s.y);
  const Point2 py = ApplyHomography(to_reference, s.x, s.y + 0.5), my = ApplyHomography(to_reference, s.x, s.y - 0.5);
  j[0][0] = px.x - mx.x, j[1][0] = px.y - mx.y;
  j[0][1] = py.x - my.x, j[1][1] = py.y - my.y;
}

}  // namespace

CfaLayout CfaLayout::Parse(const std::string& cfa) {
  if (!IsBayerPattern(cfa)) {
    Fail("rig: cfa '{}' is not one of RGGB, BGGR, GRBG, GBRG", cfa);
  }
  CfaLayout l{};
  for (int i = 0; i < 4; ++i) {
    const char c = cfa[std::size_t(i)];
    l.site[i] = BayerChannel(cfa, i & 1, i >> 1);
    if (c == 'R') l.red_x = i & 1, l.red_y = i >> 1;
    if (c == 'B') l.blue_x = i & 1, l.blue_y = i >> 1;
  }
  l.green_parity = cfa[0] == 'G' ? 0 : 1;
  return l;
}

MergeMethod ParseMergeMethod(const std::string& name) {
  if (name == "ml") return MergeMethod::kMl;
  if (name == "lpa0") return MergeMethod::kLpa0;
  if (name == "lpa1") return MergeMethod::kLpa1;
  Fail("merge method '{}' is not one of ml, lpa0, lpa1", name);
}

std::string MergeMethodName(MergeMethod m) {
  return m == MergeMethod::kMl ? "ml" : m == MergeMethod::kLpa0 ? "lpa0" : "lpa1";
}

HdrMerger::HdrMerger(const RigCalibration& rig, MergeSettings settings) : rig_(rig), settings_(settings) {
  if (rig.sensors.empty()) Fail("merge: the rig has no sensors");
  if (rig.sensors.size() > std::size_t(kMaxSensors)) {
    Fail("merge: the rig has {} sensors; the merge takes at most {}", rig.sensors.size(), kMaxSensors);
  }
  if (settings.tile < 8) Fail("merge: tile {} px is below 8", settings.tile);
  lanes_ = PickVectorWidth(settings.lanes, "merge");
  CfaLayout::Parse(rig.cfa);
  for (const SensorCalibration& s : rig.sensors) {
    models_.emplace_back(s, rig.bits);
    max_estimate_ = std::max(max_estimate_, models_.back().max_estimate());
    if (std::fabs(Determinant(s.homography_to_reference)) < 1e-12) {
      Fail("rig: sensor {}: homography_to_reference is singular", s.id);
    }
  }
}

void HdrMerger::Merge(const std::vector<const ImageU32*>& raws, ImageF* out, MergeStats* stats) const {
  if (raws.size() != rig_.sensors.size()) {
    Fail("merge: {} raw frames for a rig of {} sensors", raws.size(), rig_.sensors.size());
  }
  const int w = raws[0]->width(), h = raws[0]->height();
  for (std::size_t k = 0; k < raws.size(); ++k) {
    if (raws[k]->width() != w || raws[k]->height() != h) {
      Fail("merge: {} is {}x{} but {} is {}x{}", rig_.sensors[k].id, raws[k]->width(), raws[k]->height(),
           rig_.sensors[0].id, w, h);
    }
    if (raws[k]->channels() != 1) Fail("merge: {} has {} channels, raw frames have 1", rig_.sensors[k].id, raws[k]->channels());
  }
  if (w < 4 || h < 4) Fail("merge: frames of {}x{} are below the 4x4 a CFA needs", w, h);
  if (out->width() != w || out->height() != h || out->channels() != 3) *out = ImageF(w, h, 3);
  const CfaLayout cfa = CfaLayout::Parse(rig_.cfa);
  const int n = int(raws.size()), t = settings_.tile;
  const int tiles_x = (w + t - 1) / t, tiles_y = (h + t - 1) / t;
  std::vector<Sensor> base(static_cast<std::size_t>(n));
  for (int k = 0; k < n; ++k) {
    base[std::size_t(k)] = Sensor{raws[std::size_t(k)]->data(), w, h, &models_[std::size_t(k)],
                                  Inverse(rig_.sensors[std::size_t(k)].homography_to_reference), {{1, 0}, {0, 1}}};
  }
  // Sensors by exposure, longest first: a below-floor sensor is skipped only where a longer one
  // measures every pixel.
  std::vector<int> by_exposure(static_cast<std::size_t>(n));
  for (int k = 0; k < n; ++k) by_exposure[std::size_t(k)] = k;
  std::stable_sort(by_exposure.begin(), by_exposure.end(), [&](int a, int b) {
    return rig_.sensors[std::size_t(a)].exposure_ratio > rig_.sensors[std::size_t(b)].exposure_ratio;
  });
  struct TileCounts {
    std::int64_t clipped = 0, covered = 0, skip_clipped = 0, skip_floor = 0;
  };
  std::vector<TileCounts> counts(std::size_t(tiles_x) * tiles_y);
  const float max_estimate = clipped_value();
  ImageView<float> view = out->view();
  tbb::parallel_for(0, tiles_x * tiles_y, [&](int i) {
    const int x0 = (i % tiles_x) * t, y0 = (i / tiles_x) * t;
    const int x1 = std::min(w, x0 + t), y1 = std::min(h, y0 + t);
    TileCounts& c = counts[std::size_t(i)];
    Sensor list[kMaxSensors];
    int count = 0;
    std::array<std::array<int, 4>, kMaxSensors> windows;
    // The longest exposure with no clipped sample in the tile measures every pixel of it: a
    // shorter sensor whose signal there (read from that one's brightest sample, scaled by the
    // exposures: far less noisy than its own) stays under its read noise adds < 1/32 of the
    // weight at ND 8 and is skipped.
    const Sensor* measures_all = nullptr;
    double measures_all_max_e = 0;  // its brightest sample, its own electrons
    double measures_all_ratio = 1;
    for (int k : by_exposure) {
      const Sensor& s = base[std::size_t(k)];
      const SensorCalibration& cal = rig_.sensors[std::size_t(k)];
      const SensorInTile u = Classify(s, x0, y0, x1, y1);
      if (!u.covers) continue;
      ++c.covered;
      const bool clipped = u.lo >= s.model->clip_dn();
      const bool below_floor = measures_all != nullptr &&
                               measures_all_max_e * cal.exposure_ratio / measures_all_ratio < cal.read_noise_e;
      if (settings_.skip_sensors && (clipped || below_floor)) {
        ++(clipped ? c.skip_clipped : c.skip_floor);
        continue;
      }
      if (measures_all == nullptr && u.hi < s.model->clip_dn()) {
        measures_all = &s;
        measures_all_max_e = std::max(0.0, (u.hi - cal.black_level_dn) / cal.gain_dn_per_e);
        measures_all_ratio = cal.exposure_ratio;
      }
      Sensor& a = list[count++];
      a = s;
      if (settings_.method != MergeMethod::kMl) {  // the LPA's offsets
        LocalJacobian(cal.homography_to_reference, s.to_sensor, 0.5 * (x0 + x1), 0.5 * (y0 + y1), a.jacobian);
      }
      windows[std::size_t(count - 1)] = {u.x0 & ~1, u.y0 & ~1, u.x1, u.y1};  // from an even corner
    }
    // Each used sensor's window converted to estimates once, into this thread's reused
    // buffers: per sensor, four planes of values then four of variances.
    thread_local std::vector<std::vector<float>> buffers;
    if (buffers.size() < std::size_t(count)) buffers.resize(std::size_t(count));
    for (int q = 0; q < count; ++q) {
      const auto& [wx0, wy0, wx1, wy1] = windows[std::size_t(q)];
      const int pw = (wx1 - wx0 + 1) / 2, ph = (wy1 - wy0 + 1) / 2;
      const std::size_t plane = std::size_t(pw) * std::size_t(ph);
      std::vector<float>& b = buffers[std::size_t(q)];
      b.resize(8 * plane);
      Sensor& a = list[q];
      a.window_x = wx0, a.window_y = wy0, a.plane_stride = pw, a.plane_size = std::ptrdiff_t(plane);
      for (int p = 0; p < 4; ++p) {
        a.value[p] = b.data() + std::size_t(p) * plane;
        a.variance[p] = b.data() + std::size_t(4 + p) * plane;
      }
      for (int y = wy0; y < wy1; ++y) {
        const std::uint32_t* raw = a.raw + std::size_t(y) * w;
        const std::ptrdiff_t row = std::ptrdiff_t((y - wy0) >> 1) * pw;
        float* v[2] = {b.data() + std::size_t(Sensor::Plane(0, y)) * plane + row,
                       b.data() + std::size_t(Sensor::Plane(1, y)) * plane + row};
        const int pairs = (wx1 - wx0) / 2;  // wx0 is even: (even, odd) column pairs, then an odd tail
        a.model->ConvertPairs(raw + wx0, pairs, v[0], v[0] + 4 * plane, v[1], v[1] + 4 * plane);
        if (wx0 + 2 * pairs < wx1) {
          const Sample e = (*a.model)(raw[wx0 + 2 * pairs]);
          v[0][pairs] = e.value, v[0][4 * plane + std::size_t(pairs)] = e.variance;
        }
      }
    }
    const MergeTile tile{x0, y0, x1, y1, list, count};
    c.clipped = settings_.method == MergeMethod::kMl
                    ? MergeTileMl(cfa, tile, max_estimate, view, lanes_)
                    : MergeTileLpa(cfa, tile, settings_.method == MergeMethod::kLpa1 ? 1 : 0, max_estimate, view);
  });
  if (stats) {
    for (const TileCounts& c : counts) {
      stats->clipped_everywhere += c.clipped;
      stats->sensor_tiles += c.covered;
      stats->skipped_clipped += c.skip_clipped;
      stats->skipped_below_floor += c.skip_floor;
    }
  }
}

ImageF MergeHdr(const RigCalibration& rig, const std::vector<const ImageU32*>& raws, MergeStats* stats,
                MergeSettings settings) {
  ImageF out;
  HdrMerger(rig, settings).Merge(raws, &out, stats);
  return out;
}

}  // namespace vbl::capture
