#include "calibrate/ground_albedo.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>

#include "core/calibration_files.h"
#include "core/envmap.h"
#include "core/error.h"
#include "core/rgb_frame.h"
#include "core/exr_read.h"
#include "core/sanitize.h"
#include "core/sequence.h"

namespace vbl::calibrate {
namespace {

double Median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

}  // namespace

namespace {

// The albedo against the ground chart's white squares (see the header).
nlohmann::json GroundFromChart(const GroundOptions& o, const CameraCalibration& camera, const std::string& ground_out) {
  if (!(o.chart_white > 0 && o.chart_white <= 1)) Fail("the ground chart's white reflectance is required (its spec sheet), got {}", o.chart_white);
  if (!(o.chart_square_m > 0)) Fail("the ground chart's square size is required with --chart");
  const ExrImage img = ReadExr(o.chart);
  if (img.pixels.width() != camera.width || img.pixels.height() != camera.height || img.pixels.channels() < 3) {
    Fail("{}: {}x{}, but the plate camera is {}x{}", o.chart, img.pixels.width(), img.pixels.height(), camera.width, camera.height);
  }
  const PixelDirections dir(camera);
  const double ox = camera.position_m[0], oy = camera.position_m[1] - o.height_m, oz = camera.position_m[2];
  const double s = o.chart_square_m;
  std::vector<double> white[3], ground[3];
  for (int y = 0; y < camera.height; ++y)
    for (int x = 0; x < camera.width; ++x) {
      const Vec3 d = dir(x + 0.5, y + 0.5);
      if (!(d.y < 0)) continue;
      const double t = -oy / d.y;
      const double u = ox + t * d.x, v = oz + t * d.z;  // on the ground, chart coordinates
      const double fu = u / s + 1, fv = v / s + 1;     // square indices (0..cols, 0..rows)
      const int a = int(std::floor(fu)), b = int(std::floor(fv));
      const float* p = img.pixels.view().Pixel(x, y);
      const bool in_chart = a >= 0 && a <= o.chart_cols && b >= 0 && b <= o.chart_rows;
      if (in_chart) {
        const double iu = fu - a, iv = fv - b;
        if ((a + b) % 2 == 1 && iu > 0.2 && iu < 0.8 && iv > 0.2 && iv < 0.8)
          for (int c = 0; c < 3; ++c) white[c].push_back(p[c]);
        continue;
      }
      // The ground: beyond the margin (one square) by another square, within 3 m of the chart.
      const double du = std::max({-fu, fu - (o.chart_cols + 1), 0.0}), dv = std::max({-fv, fv - (o.chart_rows + 1), 0.0});
      const double gap = std::max(du, dv);
      if (gap < 2 || gap * s > 3 + 2 * s) continue;
      for (int c = 0; c < 3; ++c) ground[c].push_back(p[c]);
    }
  if (white[0].size() < 50 || ground[0].size() < 50) {
    Fail("{}: {} white-square and {} ground pixels seen around the chart (50 of each are needed)", o.chart, white[0].size(),
         ground[0].size());
  }
  GroundCalibration g;
  g.height_m = o.height_m;
  for (int c = 0; c < 3; ++c) {
    const double w = Median(white[c]);
    if (!(w > 0)) Fail("{}: the chart's white squares are black in channel {}", o.chart, c);
    g.albedo[c] = o.chart_white * Median(ground[c]) / w;
  }
  const nlohmann::json report = {{"method", "the ground against the ground chart's white squares"},
                                 {"chart", o.chart},
                                 {"white_reflectance", o.chart_white},
                                 {"white_pixels", white[0].size()},
                                 {"ground_pixels", ground[0].size()}};
  SaveGroundCalibration(ground_out, g, report);
  return {{"albedo", {g.albedo[0], g.albedo[1], g.albedo[2]}}, {"height_m", g.height_m}, {"report", report}};
}

}  // namespace

nlohmann::json RunGround(const GroundOptions& o, const std::string& ground_out) {
  const CameraCalibration camera = LoadCameraCalibration(o.camera);
  if (!o.chart.empty()) return GroundFromChart(o, camera, ground_out);
  const double height = camera.position_m[1] - o.height_m;
  if (!(height > 0)) {
    Fail("{}: the camera is {:.3f} m above the ground plane y = {}: it cannot see the ground", o.camera, height, o.height_m);
  }
  const SequencePattern env = SequencePattern::Parse(o.env), plate = SequencePattern::Parse(o.plate);
  std::vector<int> frames = o.frames.Resolve(env);
  if (frames.empty()) Fail("{}: no maps on disk", o.env);
  if (int(frames.size()) > o.max_frames) {
    std::vector<int> even;
    for (int i = 0; i < o.max_frames; ++i) even.push_back(frames[std::size_t(i) * (frames.size() - 1) / (o.max_frames - 1)]);
    frames = even;
  }
  // The ground pixels: those whose ray points below the horizon by more than horizon_deg.
  const PixelDirections dir(camera);
  const float below = -float(std::sin(o.horizon_deg * kPi / 180));
  std::vector<std::size_t> ground;
  for (int y = 0; y < camera.height; ++y)
    for (int x = 0; x < camera.width; ++x)
      if (dir(x + 0.5, y + 0.5).y < below) ground.push_back(std::size_t(y) * camera.width + x);
  if (ground.size() < 100) {
    Fail("{}: the plate camera sees {} ground pixels (at least 100 are needed): no ground to estimate", o.camera,
         ground.size());
  }
  std::vector<double> per_frame[3];
  for (int f : frames) {
    const std::string ep = env.PathFor(f), pp = plate.PathFor(f);
    const RgbFrame map = ReadRgbFrame(ep, f, [&](int w, int h, bool rgb) {
      if (w != 2 * h || !rgb) Fail("{}: frame {}: not an RGB lat-long map ({}x{})", ep, f, w, h);
    });
    const Vec3 e = UpperHemisphereIrradiance(map.pixels.view());
    const RgbFrame pl = ReadRgbFrame(pp, f, [&](int w, int h, bool rgb) {
      if (w != camera.width || h != camera.height || !rgb) {
        Fail("{}: frame {}: the plate is {}x{}{}, the camera {}x{}", pp, f, w, h, rgb ? "" : " without RGB", camera.width, camera.height);
      }
    }, o.plate_space);
    const double ec[3] = {e.x, e.y, e.z};
    for (int c = 0; c < 3; ++c) {
      if (!(ec[c] > 0)) Fail("{}: frame {}: the map's upper hemisphere is black in channel {}: nothing lights the ground", ep, f, c);
      std::vector<double> ratio;
      ratio.reserve(ground.size());
      const float* px = pl.pixels.pixels().data();
      const int nc = pl.pixels.channels();
      for (std::size_t i : ground) ratio.push_back(kPi * px[i * nc + c] / ec[c]);
      per_frame[c].push_back(Median(ratio));
    }
  }
  GroundCalibration g;
  g.height_m = o.height_m;
  nlohmann::json spread = nlohmann::json::array();
  for (int c = 0; c < 3; ++c) {
    g.albedo[c] = Median(per_frame[c]);
    std::vector<double> dev;
    for (double v : per_frame[c]) dev.push_back(std::fabs(v - g.albedo[c]));
    spread.push_back(Median(dev));
  }
  const nlohmann::json report = {{"frames", frames.size()},
                                 {"ground_pixels", ground.size()},
                                 {"albedo_spread_over_frames", spread},
                                 {"method", "median of pi L / E over the plate's ground pixels, median over frames"}};
  SaveGroundCalibration(ground_out, g, report);
  return {{"albedo", {g.albedo[0], g.albedo[1], g.albedo[2]}}, {"height_m", g.height_m}, {"report", report}};
}

}  // namespace vbl::calibrate
