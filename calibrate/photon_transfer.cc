#include "calibrate/photon_transfer.h"

#include <algorithm>
#include <cmath>
#include <map>

#include "core/error.h"

namespace vbl::calibrate {
namespace {

struct PairStats {
  double mean = 0, var = 0;
  std::uint32_t max = 0;
};

PairStats Stats(const std::string& sensor, const ImageU32& a, const ImageU32& b) {
  if (a.width() != b.width() || a.height() != b.height()) {
    Fail("{}: frames of different sizes ({}x{} and {}x{})", sensor, a.width(), a.height(),
         b.width(), b.height());
  }
  const std::size_t n = a.pixels().size();
  double sum = 0, sum_d = 0, sum_d2 = 0;
  PairStats s;
  for (std::size_t i = 0; i < n; ++i) {
    const double x = a.pixels()[i], y = b.pixels()[i];
    sum += x + y;
    const double d = x - y;
    sum_d += d;
    sum_d2 += d * d;
    s.max = std::max({s.max, a.pixels()[i], b.pixels()[i]});
  }
  s.mean = sum / (2.0 * n);
  s.var = 0.5 * (sum_d2 / n - (sum_d / n) * (sum_d / n));
  return s;
}

// The largest value shared by at least 0.01% of the frame: where values pile up at the clip.
std::uint32_t PileUp(const ImageU32& img) {
  const std::uint32_t mx = *std::max_element(img.pixels().begin(), img.pixels().end());
  std::size_t at_max = 0;
  for (std::uint32_t v : img.pixels()) at_max += v == mx;
  // Noise spreads unclipped values; three or more pixels at exactly the maximum are a clip.
  return at_max >= 3 ? mx : 0;
}

}  // namespace

PhotonTransfer FitPhotonTransfer(const std::string& sensor, const std::vector<ImageU32>& darks,
                                 const std::vector<FramePair>& flats,
                                 const std::vector<const ImageU32*>& extra, int bits) {
  if (darks.size() < 2) Fail("{}: photon transfer needs at least 2 dark frames, got {}", sensor, darks.size());
  PhotonTransfer pt;
  // Dark: mean over all frames, temporal variance over consecutive pairs.
  double mean = 0, var = 0;
  int pairs = 0;
  for (std::size_t i = 0; i + 1 < darks.size(); i += 2) {
    const PairStats s = Stats(sensor, darks[i], darks[i + 1]);
    mean += s.mean;
    var += s.var;
    ++pairs;
  }
  pt.black_level_dn = mean / pairs;
  pt.dark_var = var / pairs;

  // Saturation first: levels at the clip must stay out of the fit.
  std::uint32_t sat = 0;
  for (const auto& f : flats) sat = std::max({sat, PileUp(f.a), PileUp(f.b)});
  for (const ImageU32* e : extra) sat = std::max(sat, PileUp(*e));
  pt.saturation_dn = sat > 0 ? sat : std::pow(2.0, bits) - 1;

  for (const auto& f : flats) {
    const PairStats s = Stats(sensor, f.a, f.b);
    PhotonTransferLevel l;
    l.mean_dn = s.mean;
    l.temporal_var = s.var;
    // Below 90% of the way to saturation, and clearly above the dark level.
    l.used = s.mean < pt.black_level_dn + 0.9 * (pt.saturation_dn - pt.black_level_dn) &&
             s.mean > pt.black_level_dn + 5 * std::sqrt(pt.dark_var);
    pt.levels.push_back(l);
  }
  // var - var_dark = K (mean - b): least squares through the origin, each level weighted by
  // 1/var^2 (the variance of a variance estimate grows as its square).
  double sxy = 0, sxx = 0;
  int used = 0;
  for (const auto& l : pt.levels) {
    if (!l.used) continue;
    const double x = l.mean_dn - pt.black_level_dn, y = l.temporal_var - pt.dark_var;
    const double w = 1.0 / (l.temporal_var * l.temporal_var);
    sxy += w * x * y;
    sxx += w * x * x;
    ++used;
  }
  if (used < 2) {
    Fail("{}: only {} flat-field level(s) between the noise floor and saturation; photon transfer "
         "needs at least 2", sensor, used);
  }
  pt.gain_dn_per_e = sxy / sxx;
  if (!(pt.gain_dn_per_e > 0)) Fail("{}: the photon-transfer slope is {} (not positive)", sensor, pt.gain_dn_per_e);
  double ss = 0;
  for (const auto& l : pt.levels) {
    if (!l.used) continue;
    const double x = l.mean_dn - pt.black_level_dn, y = l.temporal_var - pt.dark_var;
    const double r = (y - pt.gain_dn_per_e * x) / std::max(y, 1e-9);
    ss += r * r;
  }
  pt.fit_rms = std::sqrt(ss / used);
  pt.read_noise_e = std::sqrt(std::max(0.0, pt.dark_var - 1.0 / 12.0)) / pt.gain_dn_per_e;
  return pt;
}

}  // namespace vbl::calibrate
