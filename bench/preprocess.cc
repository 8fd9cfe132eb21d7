// bench/preprocess: mirror ball -> lat-long, time per frame against error, side by side with
// cv::remap (bilinear on the same exact tables) and pfstools' pfspanoramic, in one run.
// Input: the reference sensor's radiance from a vbl-fixture shot (what an ideal merge gives),
// 1024x1024 float RGB, ball radius 480 px, output 2048x1024; error against the truth maps outside
// the hidden cone (preprocess/latlong_error.h).
#include <fmt/format.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <tbb/global_control.h>

#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdlib>
#include <filesystem>

#include "bench/common/bench_report.h"
#include "core/exr_read.h"
#include "core/exr_write.h"
#include "fixtures/fixture.h"
#include "core/ball_finder.h"
#include "preprocess/hidden_region.h"
#include "preprocess/latlong_error.h"
#include "preprocess/latlong_remap.h"

namespace fs = std::filesystem;
using namespace vbl;

namespace {

struct Totals {
  double seconds = 0, rmse = 0, rel = 0, sun = 0, centre_ss = 0;
  int frames = 0;
  void Add(double s, const preprocess::LatLongError& e, double sun_ratio) {
    seconds += s;
    rmse += e.rmse;
    rel += e.rel_err;
    sun += sun_ratio;
    ++frames;
  }
  nlohmann::json Metrics() const {
    return {{"ms_per_frame", 1e3 * seconds / frames},
            {"rmse", rmse / frames},
            {"rel_err", rel / frames},
            {"sun_energy_ratio", sun / frames}};
  }
};

// pfspanoramic's lat-long ("polar") has its own orientation; try the mirror and quarter-turn
// variants and keep the one closest to the truth (the most favourable reading for the peer).
ImageF Reorient(const ImageF& m, bool mirror, int quarter) {
  ImageF out(m.width(), m.height(), 3);
  for (int y = 0; y < m.height(); ++y)
    for (int x = 0; x < m.width(); ++x) {
      int sx = mirror ? m.width() - 1 - x : x;
      sx = (sx + quarter * m.width() / 4) % m.width();
      for (int c = 0; c < 3; ++c) out(x, y, c) = m(sx, y, c);
    }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"mirror ball -> lat-long: time and error, vbl beside cv::remap and pfspanoramic"};
  int frames = 3, threads = 2, repeats = 3;
  bool quick = false;
  std::string scratch = "out/bench/tmp-preprocess";
  app.add_option("--frames", frames)->capture_default_str();
  app.add_option("--threads", threads)->capture_default_str();
  app.add_option("--repeats", repeats, "best of N for timings")->capture_default_str();
  app.add_flag("--quick", quick, "a 256 px probe (smoke test)");
  CLI11_PARSE(app, argc, argv);
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
  cv::setNumThreads(threads);
  fs::create_directories(scratch);

  nlohmann::json j = fixtures::PresetJson("demo");
  const int size = quick ? 256 : 1024;
  const double radius = quick ? 110 : 480;
  for (const std::string& s :
       {fmt::format("frames={}", frames), fmt::format("probe.width={}", size),
        fmt::format("probe.height={}", size), fmt::format("probe.ball_radius_px={}", radius),
        std::string("probe.yaw_deg=0"), std::string("probe.vibration_step_px=1.5"),
        fmt::format("calib.checker_square_px={}", size / 20)}) {
    fixtures::ApplySetting(j, s);
  }
  const fixtures::Fixture fixture(fixtures::FromJson(j, "bench/preprocess"));
  ProbeCalibration cal;
  cal.width = cal.height = size;
  cal.ball = fixture.rig().BallAt(-1);
  cal.probe_to_world = fixture.rig().ProbeToWorld();
  cal.reflectance = fixture.params().probe.reflectance;
  const int out_h = quick ? 256 : 1024;
  const int out_w = 2 * out_h;
  const double exclude = 2 * preprocess::DefaultHiddenConeDeg(cal) * kPi / 180;
  const Vec3 sun = fixture.environment().sun_direction();

  preprocess::LatLongRemap remap(cal, out_w, out_h);
  bench::Report report("preprocess");
  nlohmann::json params = {{"probe", fmt::format("{}x{} float RGB", size, size)},
                           {"ball_radius_px", radius},
                           {"output", fmt::format("{}x{}", out_w, out_h)},
                           {"frames", frames},
                           {"threads", threads}};
  report.Add("vbl-table-build", false, params, remap.stats().build_ms / 1e3,
             {{"mean_taps", remap.stats().mean_taps}, {"max_taps", remap.stats().max_taps}});

  Totals vbl, stabilised, cvremap, pfs;
  bool have_pfs = std::system("command -v pfspanoramic >/dev/null 2>&1") == 0;
  std::string pfs_variant;
  for (int t = 0; t < frames; ++t) {
    const ImageF truth = fixture.TruthEnv(t);
    const MirrorBall ball = fixture.rig().BallAt(t);
    const ImageF probe = fixture.rig().SensorRadiance(0, ball, truth.view());
    ImageF out(out_w, out_h, 3);

    // vbl, ball centre known.
    double s = bench::BestSeconds(repeats, [&] { remap.Apply(probe.view(), ball.cx, ball.cy, out.view()); });
    vbl.Add(s, preprocess::CompareToTruth(out, truth, cal, exclude),
            preprocess::SourceEnergyRatio(out, truth, sun, 0.1));

    // vbl, ball found in the frame (the stage's default path).
    BallFit fit;
    s = bench::BestSeconds(repeats, [&] {
      fit = FindBall(probe.view(), cal.ball);
      remap.Apply(probe.view(), fit.cx, fit.cy, out.view());
    });
    stabilised.Add(s, preprocess::CompareToTruth(out, truth, cal, exclude),
                   preprocess::SourceEnergyRatio(out, truth, sun, 0.1));
    stabilised.centre_ss += std::pow(fit.cx - ball.cx, 2) + std::pow(fit.cy - ball.cy, 2);

    // cv::remap, bilinear, on exact tables for the true centre (maps built outside the timing).
    std::vector<float> mx, my;
    remap.CentreCoordinates(ball.cx, ball.cy, mx, my);
    const cv::Mat map_x(out_h, out_w, CV_32F, mx.data()), map_y(out_h, out_w, CV_32F, my.data());
    const cv::Mat src(size, size, CV_32FC3, const_cast<float*>(probe.data()));
    cv::Mat dst;
    s = bench::BestSeconds(repeats, [&] {
      cv::remap(src, dst, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
      dst *= 1.0 / cal.reflectance;
    });
    ImageF cv_out(out_w, out_h, 3);
    std::memcpy(cv_out.data(), dst.ptr<float>(), cv_out.pixels().size() * sizeof(float));
    cvremap.Add(s, preprocess::CompareToTruth(cv_out, truth, cal, exclude),
                preprocess::SourceEnergyRatio(cv_out, truth, sun, 0.1));

    // pfspanoramic: the ball cropped to its square, reflectance divided out, FLOAT EXR through
    // pfsin/pfsout (its time includes that I/O).
    if (have_pfs) {
      const int x0 = int(std::lround(ball.cx - radius)), y0 = int(std::lround(ball.cy - radius));
      const int n = int(2 * radius);
      ImageF crop(n, n, 3);
      for (int y = 0; y < n; ++y)
        for (int x = 0; x < n; ++x)
          for (int c = 0; c < 3; ++c)
            crop(x, y, c) = probe(std::clamp(x0 + x, 0, size - 1), std::clamp(y0 + y, 0, size - 1), c) /
                            float(cal.reflectance);
      ExrWriteOptions o;
      o.pixel_type = ExrPixelType::kFloat;
      o.compression = Imf::NO_COMPRESSION;
      WriteExr(scratch + "/ball.exr", crop.view(), Metadata{}, o);
      const std::string cmd = fmt::format(
          "pfsin {0}/ball.exr | pfspanoramic mirrorball+polar -w {1} -h {2} -i | pfsout {0}/pfs.exr",
          scratch, out_w, out_h);
      s = bench::BestSeconds(1, [&] {
        if (std::system(cmd.c_str()) != 0) have_pfs = false;
      });
      if (have_pfs) {
        const ImageF raw = ReadExr(scratch + "/pfs.exr").pixels;
        double best = 1e300;
        preprocess::LatLongError best_err;
        ImageF best_map;
        for (int mirror = 0; mirror < 2; ++mirror)
          for (int q = 0; q < 4; ++q) {
            ImageF m = Reorient(raw, mirror, q);
            const auto e = preprocess::CompareToTruth(m, truth, cal, exclude);
            if (e.rel_err < best) {
              best = e.rel_err;
              best_err = e;
              best_map = std::move(m);
              pfs_variant = fmt::format("mirror={} quarter_turns={}", mirror, q);
            }
          }
        pfs.Add(s, best_err, preprocess::SourceEnergyRatio(best_map, truth, sun, 0.1));
      }
    }
  }
  report.Add("vbl", false, params, vbl.seconds / frames, vbl.Metrics());
  nlohmann::json m = stabilised.Metrics();
  m["center_err_px"] = std::sqrt(stabilised.centre_ss / frames);
  report.Add("vbl-stabilised", false, params, stabilised.seconds / frames, m);
  report.Add("cv-remap-bilinear", true, params, cvremap.seconds / frames, cvremap.Metrics());
  if (pfs.frames > 0) {
    nlohmann::json pp = params;
    pp["orientation"] = pfs_variant;
    report.Add("pfspanoramic", true, pp, pfs.seconds / pfs.frames, pfs.Metrics());
  } else {
    std::fprintf(stderr, "bench/preprocess: pfspanoramic not found (Debian package pfstools); its row is left out\n");
  }
  report.Finish();
  fs::remove_all(scratch);
  return 0;
}
