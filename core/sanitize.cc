#include "core/sanitize.h"

#include <spdlog/spdlog.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <cmath>
#include <limits>

#include "core/error.h"

namespace vbl {

SanitizeCounts SanitizeChannel(ImageView<float> img, int c, float limit) {
  return tbb::parallel_reduce(
      tbb::blocked_range<int>(0, img.height()), SanitizeCounts{},
      [&](const tbb::blocked_range<int>& rows, SanitizeCounts counts) {
        const int c0 = c < 0 ? 0 : c;
        const int c1 = c < 0 ? img.channels() : c + 1;
        for (int y = rows.begin(); y < rows.end(); ++y) {
          float* row = img.Row(y);
          for (int x = 0; x < img.width(); ++x) {
            for (int k = c0; k < c1; ++k) {
              float& v = row[std::ptrdiff_t(x) * img.channels() + k];
              if (std::isfinite(v)) continue;
              if (std::isnan(v)) {
                v = 0.0f;
                ++counts.nan;
              } else {
                v = v > 0 ? limit : -limit;
                ++counts.inf;
              }
            }
          }
        }
        return counts;
      },
      [](SanitizeCounts a, const SanitizeCounts& b) { return a += b; });
}

namespace {

// Replaces channel c's non-finite values: NaN -> 0, +Inf -> hi, -Inf -> lo.
void ReplaceNonFinite(ImageView<float> img, int c, float lo, float hi) {
  tbb::parallel_for(tbb::blocked_range<int>(0, img.height()), [&](const tbb::blocked_range<int>& rows) {
    for (int y = rows.begin(); y < rows.end(); ++y) {
      float* row = img.Row(y);
      for (int x = 0; x < img.width(); ++x) {
        float& v = row[std::ptrdiff_t(x) * img.channels() + c];
        if (!std::isfinite(v)) v = std::isnan(v) ? 0.0f : (v > 0 ? hi : lo);
      }
    }
  });
}

}  // namespace

SanitizeCounts SanitizeToFiniteRange(ImageView<float> img, int c) {
  SanitizeCounts total;
  const int c0 = c < 0 ? 0 : c, c1 = c < 0 ? img.channels() : c + 1;
  for (int k = c0; k < c1; ++k) {
    const ChannelStats s = ComputeChannelStats(img, k);  // the finite range and the counts, one pass
    if (s.nan + s.inf == 0) continue;
    ReplaceNonFinite(img, k, float(std::min(0.0, s.min)), float(std::max(0.0, s.max)));
    total.nan += s.nan;
    total.inf += s.inf;
  }
  return total;
}

void CheckInputFrame(const std::string& path, int frame, const SanitizeCounts& replaced, std::int64_t samples) {
  if (replaced.total() == 0) return;
  const double share = samples > 0 ? double(replaced.total()) / double(samples) : 1.0;
  if (2 * replaced.total() > samples) {
    Fail("{}: frame {}: {} of its {} samples are NaN or Inf ({:.1f}%): refusing to use it", path, frame,
         replaced.total(), samples, 100 * share);
  }
  spdlog::warn("{}: frame {}: {} NaN and {} Inf samples ({:.3g}%) replaced at input (NaN by 0, Inf by the frame's finite extremes)",
               path, frame, replaced.nan, replaced.inf, 100 * share);
}

SanitizeCounts CountNonFinite(ImageView<const float> img, int c) {
  SanitizeCounts total;
  const int c0 = c < 0 ? 0 : c, c1 = c < 0 ? img.channels() : c + 1;
  for (int k = c0; k < c1; ++k) {
    const ChannelStats s = ComputeChannelStats(img, k);
    total += SanitizeCounts{s.nan, s.inf};
  }
  return total;
}

ChannelStats ComputeChannelStats(ImageView<const float> img, int c) {
  struct Acc {
    double min = std::numeric_limits<double>::infinity();
    double max = -std::numeric_limits<double>::infinity();
    double sum = 0;
    std::int64_t finite = 0, nan = 0, inf = 0;
  };
  const Acc acc = tbb::parallel_reduce(
      tbb::blocked_range<int>(0, img.height()), Acc{},
      [&](const tbb::blocked_range<int>& rows, Acc a) {
        for (int y = rows.begin(); y < rows.end(); ++y) {
          const float* row = img.Row(y);
          double row_sum = 0;  // per-row partial sums keep the double total accurate
          for (int x = 0; x < img.width(); ++x) {
            const float v = row[std::ptrdiff_t(x) * img.channels() + c];
            if (std::isnan(v)) {
              ++a.nan;
            } else if (std::isinf(v)) {
              ++a.inf;
            } else {
              a.min = std::min(a.min, double(v));
              a.max = std::max(a.max, double(v));
              row_sum += v;
              ++a.finite;
            }
          }
          a.sum += row_sum;
        }
        return a;
      },
      [](Acc a, const Acc& b) {
        a.min = std::min(a.min, b.min);
        a.max = std::max(a.max, b.max);
        a.sum += b.sum;
        a.finite += b.finite;
        a.nan += b.nan;
        a.inf += b.inf;
        return a;
      });
  ChannelStats s;
  s.nan = acc.nan;
  s.inf = acc.inf;
  if (acc.finite > 0) {
    s.min = acc.min;
    s.max = acc.max;
    s.mean = acc.sum / double(acc.finite);
  }
  return s;
}

}  // namespace vbl
