// bench/capture_merge: the multi-sensor HDR merge — frames/s beside its error against the
// fixture's true radiance, at the camera preset's 2336x1752 x 4 sensors — side by side with what a
// user would otherwise run: OpenCV's
// MergeDebevec and MergeRobertson, fed each sensor demosaiced (cv::cvtColor with the code for the
// rig's CFA), registered to the reference sensor (cv::warpPerspective with the true homographies)
// and quantised to 8 bits (the only depth they accept), with the true exposure times, and either
// the linear response they should find or the one their own Calibrate* recovers. OpenCV's output
// is in arbitrary units: each channel is scaled to the truth by least squares first (the most
// favourable reading); vbl's is compared as it is, in reference electrons. Also: the peak
// memory of the process, and `vbl-record`: the recorder's throughput (replay -> lossless EXR) in
// MB/s of raw pixels against the rig's raw rate.
#include <fmt/format.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/photo.hpp>
#include <tbb/global_control.h>

#include <CLI/CLI.hpp>
#include <cmath>

#include <sys/resource.h>

#include <chrono>
#include <memory>
#include <filesystem>

#include "bench/common/bench_report.h"
#include "bench/common/opencv_bayer.h"
#include "capture/hdr_merge.h"
#include "capture/merge_efficiency.h"
#include "capture/recorder.h"
#include "core/exr_write.h"
#include "core/simd.h"
#include "fixtures/fixture.h"
#include "fixtures/random.h"

namespace fs = std::filesystem;
using namespace vbl;

namespace {

struct MergeError {
  double rel_rmse = 0, bias = 0;
  std::array<double, 3> scale{1, 1, 1};
  int pixels = 0;
};

// Over pixel-channels where the truth is smooth (no edge within 2 px), above the noise floor and
// below the sun; `fit_scale` first scales each channel of the estimate to the truth by least
// squares (OpenCV's output is in units of its own: a white balance of the peer's choosing is
// the fairest reading, as vbl's per-channel gains come from its calibration).
MergeError Compare(const ImageF& est, const ImageF& truth, bool fit_scale) {
  const int w = truth.width(), h = truth.height();
  struct Sample {
    double est, truth;
    int c;
  };
  std::vector<Sample> v;
  for (int y = 3; y < h - 3; y += 2)
    for (int x = 3; x < w - 3; x += 2)
      for (int c = 0; c < 3; ++c) {
        const double e = truth(x, y, c);
        double lo = e, hi = e;
        for (int dy = -2; dy <= 2; ++dy)
          for (int dx = -2; dx <= 2; ++dx) {
            lo = std::min(lo, double(truth(x + dx, y + dy, c)));
            hi = std::max(hi, double(truth(x + dx, y + dy, c)));
          }
        if (hi > 1.02 * lo || e < 50 || e > 1e6) continue;
        v.push_back({est(x, y, c), e, c});
      }
  MergeError r;
  if (fit_scale) {
    std::array<double, 3> st{}, ss{};
    for (const Sample& p : v) st[p.c] += p.est / p.truth, ss[p.c] += (p.est / p.truth) * (p.est / p.truth);
    for (int c = 0; c < 3; ++c)
      if (ss[c] > 0) r.scale[c] = st[c] / ss[c];  // minimises sum (s a / b - 1)^2 over the channel
  }
  double sq = 0, bias = 0;
  for (const Sample& p : v) {
    const double rel = r.scale[p.c] * p.est / p.truth - 1;
    sq += rel * rel;
    bias += rel;
  }
  r.pixels = int(v.size());
  if (!v.empty()) r.rel_rmse = std::sqrt(sq / v.size()), r.bias = bias / v.size();
  return r;
}

// Flat fields of the preset's sensors (PRNU off: the spread is noise alone) at three levels —
// the reference sensor at 40% of its well, 10x and 100x that — for the merge's variance against
// the bound of its per-sensor estimates; 320x320, so the slow methods take seconds.
class EfficiencyCase {
 public:
  explicit EfficiencyCase(const std::string& preset) {
    nlohmann::json j = fixtures::PresetJson(preset);
    fixtures::ApplySetting(j, "probe.width=320");
    fixtures::ApplySetting(j, "probe.height=320");
    fixtures::ApplySetting(j, "probe.ball_radius_px=120");
    fixtures::ApplySetting(j, "calib.checker_square_px=24");
    fixtures::ApplySetting(j, "probe.prnu=0");
    fixture_ = std::make_unique<fixtures::Fixture>(fixtures::FromJson(j, "bench-flat"));
    rig_ = fixtures::TrueRigCalibration(*fixture_);
    const double full_well = fixture_->params().sensors[0].full_well_e;
    for (double level : {0.4 * full_well, 4 * full_well, 40 * full_well}) {
      const double radiance = fixture_->rig().GreyRadianceFor(level);
      const ImageF flat(320, 320, 3, float(radiance));
      Level l;
      for (int k = 0; k < fixture_->rig().sensor_count(); ++k) {
        l.raws.push_back(fixture_->rig().Expose(k, flat.view(), 1.0, fixtures::StreamKind::kFlat, int(levels_.size())));
      }
      l.truth = fixture_->rig().ReferenceElectrons({radiance, radiance, radiance});
      levels_.push_back(std::move(l));
    }
  }
  double WorstRatio(const capture::MergeSettings& settings) const {
    double worst = 0;
    for (const Level& l : levels_) {
      std::vector<const ImageU32*> ptrs;
      for (const auto& r : l.raws) ptrs.push_back(&r);
      const capture::MergeEfficiency e = capture::MeasureMergeEfficiency(rig_, settings, ptrs, l.truth);
      for (double r : e.ratio) worst = std::max(worst, r);
    }
    return worst;
  }

 private:
  struct Level {
    std::vector<ImageU32> raws;
    std::array<double, 3> truth{};
  };
  std::unique_ptr<fixtures::Fixture> fixture_;
  RigCalibration rig_;
  std::vector<Level> levels_;
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"capture merge: time and error of vbl's merge beside OpenCV MergeDebevec / MergeRobertson"};
  int threads = 2, repeats = 3;
  std::string preset = "camera", scratch = "out/bench/tmp-capture";
  app.add_option("--threads", threads)->capture_default_str();
  app.add_option("--repeats", repeats, "best of N for timings")->capture_default_str();
  app.add_option("--preset", preset, "fixture preset (tiny: a smoke test)")->capture_default_str();
  bool only_ml = false;
  int lanes = 0;
  std::vector<int> lanes_allowed = VectorWidths();
  lanes_allowed.push_back(0);
  app.add_option("--lanes", lanes, "the ML kernel's vector width: 0 the widest this CPU runs, 1 scalar, 4, 8, 16")
      ->check(CLI::IsMember(lanes_allowed))
      ->capture_default_str();
  app.add_flag("--only-ml", only_ml, "time the ML merge alone (for profiling: no LPA, peers, recorder or flats)");
  CLI11_PARSE(app, argc, argv);
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
  cv::setNumThreads(threads);

  const fixtures::Fixture fx(fixtures::FromJson(fixtures::PresetJson(preset), "bench"));
  const RigCalibration rig = fixtures::TrueRigCalibration(fx);
  const int n = int(rig.sensors.size());
  std::vector<ImageU32> raws;
  for (int k = 0; k < n; ++k) raws.push_back(fx.SensorFrame(k, 0));
  std::vector<const ImageU32*> ptrs;
  for (const auto& r : raws) ptrs.push_back(&r);
  // The truth in the merge's units (fixtures ProbeRig::ReferenceElectrons).
  const ImageF truth =
      fx.rig().ReferenceElectrons(fx.rig().SensorRadiance(0, fx.rig().BallAt(0), fx.TruthEnv(0).view()).view());
  const double rig_mb_s = double(n) * raws[0].width() * raws[0].height() * 2 * fx.params().fps / 1e6;
  const nlohmann::json params = {{"preset", preset}, {"sensors", n},
                                 {"size", fmt::format("{}x{}", raws[0].width(), raws[0].height())}, {"threads", threads}};
  bench::Report report("capture_merge");

  // vbl's three reconstructions, each prepared once (its tables) and merging into a reused
  // frame, as a stream of frames would; var_over_crb from flat fields (capture/merge_efficiency.h).
  const EfficiencyCase flats(preset);
  ImageF hdr;
  // ml at the widest vector width this CPU runs ("vbl-ml"), then at the narrower ones (the
  // same numbers to float rounding; what a CPU without AVX-512 or AVX2 gets), then the LPA.
  struct Config {
    std::string name;
    capture::MergeSettings settings;
  };
  std::vector<Config> configs = {{"vbl-ml", {}}};
  const std::vector<int> lanes_here = VectorWidths();
  for (auto l = lanes_here.rbegin() + 1; l != lanes_here.rend() && *l > 1; ++l) {
    capture::MergeSettings narrow;
    narrow.lanes = *l;
    configs.push_back({fmt::format("vbl-ml-lanes{}", *l), narrow});
  }
  configs.push_back({"vbl-lpa0", capture::MergeSettings{capture::MergeMethod::kLpa0}});
  configs.push_back({"vbl-lpa1", capture::MergeSettings{capture::MergeMethod::kLpa1}});
  for (const Config& config : only_ml ? std::vector<Config>{} : configs) {
    const capture::HdrMerger merger(rig, config.settings);
    const bool ml = config.settings.method == capture::MergeMethod::kMl;
    capture::MergeStats stats;
    merger.Merge(ptrs, &hdr, &stats);  // warm: the output's pages
    // ml takes ~40 ms a frame: best of many, against the machine's noise.
    const double s = bench::BestSeconds(ml ? 5 * repeats : 1, [&] { merger.Merge(ptrs, &hdr, nullptr); });
    const MergeError e = Compare(hdr, truth, false);
    nlohmann::json row_params = params;
    if (ml) row_params["lanes"] = merger.lanes();
    report.Add(config.name, false, row_params, s,
               {{"fps", 1 / s}, {"ms_per_frame", 1e3 * s}, {"rel_rmse", e.rel_rmse}, {"rel_bias", e.bias},
                {"var_over_crb", flats.WorstRatio(config.settings)}, {"pixels", e.pixels},
                {"skipped_sensor_tiles", double(stats.skipped_sensor_tiles()) / double(std::max<std::int64_t>(1, stats.sensor_tiles))},
                {"target_fps", 30}});
  }

  if (only_ml) {  // not written to out/bench (a partial table would replace the full one)
    fmt::print("vbl-ml alone, {} lanes: {:.1f} ms per frame (best of {})\n", lanes, 1e3 * bench::BestSeconds(repeats, [&] {
      capture::MergeSettings ml;
      ml.lanes = lanes;
      capture::HdrMerger(rig, ml).Merge(ptrs, &hdr, nullptr);
    }), repeats);
    return 0;
  }

  // OpenCV: each sensor demosaiced, warped to the reference, quantised to 8 bits.
  const int code = bench::OpenCvBayerToRgb(rig.cfa);
  std::vector<cv::Mat> images;
  std::vector<float> times;
  const double prep_s = bench::BestSeconds(1, [&] {
    images.clear();
    times.clear();
    for (int k = 0; k < n; ++k) {
      const SensorCalibration& s = rig.sensors[std::size_t(k)];
      const ImageU32& r = raws[std::size_t(k)];
      cv::Mat bayer(r.height(), r.width(), CV_8U);
      for (int y = 0; y < r.height(); ++y)
        for (int x = 0; x < r.width(); ++x) {
          const double v = (double(r(x, y, 0)) - s.black_level_dn) / (s.saturation_dn - s.black_level_dn) * 255.0;
          bayer.at<std::uint8_t>(y, x) = cv::saturate_cast<std::uint8_t>(v);
        }
      cv::Mat rgb, reg;
      cv::cvtColor(bayer, rgb, code);
      cv::Mat hm(3, 3, CV_64F);
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) hm.at<double>(i, j) = s.homography_to_reference.m[i][j];
      cv::warpPerspective(rgb, reg, hm, rgb.size(), cv::INTER_LINEAR);
      images.push_back(reg);
      times.push_back(float(fx.params().sensors[k].exposure_s * fx.params().sensors[k].nd));
    }
  });
  cv::Mat linear(256, 1, CV_32FC3);
  for (int i = 0; i < 256; ++i) linear.at<cv::Vec3f>(i) = cv::Vec3f(float(std::max(i, 1)), float(std::max(i, 1)), float(std::max(i, 1)));
  auto to_image = [&](const cv::Mat& m) {
    ImageF out(m.cols, m.rows, 3);
    for (int y = 0; y < m.rows; ++y)
      for (int x = 0; x < m.cols; ++x) {
        const cv::Vec3f p = m.at<cv::Vec3f>(y, x);
        for (int c = 0; c < 3; ++c) out(x, y, c) = p[c];
      }
    return out;
  };
  // Each peer twice: with the linear response it should find given to it, and with the response
  // it recovers itself from these exposures (cv::CalibrateDebevec / CalibrateRobertson, what a
  // user of OpenCV would run; its time is counted once per take, not per frame).
  for (const std::string method : {"debevec", "robertson"}) {
    for (const bool own_response : {false, true}) {
      // A copy: cv::Mat assignment shares the buffer, and Calibrate* writes its curve into it.
      cv::Mat response = own_response ? cv::Mat() : linear.clone();
      double calibrate_s = 0;
      if (own_response) {
        calibrate_s = bench::BestSeconds(1, [&] {
          if (method == "debevec") {
            cv::createCalibrateDebevec()->process(images, response, times);
          } else {
            cv::createCalibrateRobertson()->process(images, response, times);
          }
        });
      }
      cv::Mat out;
      const double s = bench::BestSeconds(repeats, [&] {
        if (method == "debevec") {
          cv::createMergeDebevec()->process(images, out, times, response);
        } else {
          cv::createMergeRobertson()->process(images, out, times, response);
        }
      });
      const MergeError e = Compare(to_image(out), truth, true);
      const std::string name = "opencv-" + method + (own_response ? "-own-response" : "");
      report.Add(name, true, params, s + prep_s,
                 {{"fps", 1 / (s + prep_s)}, {"ms_per_frame", 1e3 * (s + prep_s)}, {"merge_ms", 1e3 * s},
                  {"calibrate_response_s", calibrate_s}, {"rel_rmse", e.rel_rmse}, {"rel_bias", e.bias},
                  {"fitted_scale", e.scale}, {"pixels", e.pixels},
                  {"input", "8-bit, demosaiced, registered"},
                  {"response", own_response ? "recovered by OpenCV" : "linear (given)"}});
    }
  }

  // The recorder: these raw frames replayed (as fast as they read) into lossless EXR, with the
  // default PIZ and uncompressed (what a fast disk allows).
  {
    const int frames = 6;
    fs::remove_all(scratch);
    fs::create_directories(scratch + "/raw");
    RigCalibration replay = rig;
    for (int k = 0; k < n; ++k) {
      const std::string id = rig.sensors[std::size_t(k)].id;
      for (int f = 1; f <= frames; ++f) WriteExrUint(fmt::format("{}/raw/{}.{:04d}.exr", scratch, id, f), raws[std::size_t(k)].view(), {});
      replay.sensors[std::size_t(k)].acquisition.source = fmt::format("replay:{}/raw/{}.####.exr", scratch, id);
    }
    SaveRigCalibration(scratch + "/rig.json", replay);
    for (const std::string compression : {"piz", "none"}) {
      capture::RecordOptions ro;
      ro.rig = scratch + "/rig.json";
      ro.out = scratch + "/recorded-" + compression;
      ro.real_time = false;
      ro.status_every_s = 1e9;
      ro.compression = compression;
      const auto t0 = std::chrono::steady_clock::now();
      const capture::RecordResult rr = capture::RunRecord(ro);
      const double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      const double mb = double(rr.summary.written) * n * raws[0].width() * raws[0].height() * 2 / 1e6;
      nlohmann::json record_params = params;
      record_params["compression"] = compression;
      report.Add(compression == "piz" ? "vbl-record" : "vbl-record-" + compression, false, record_params, sec,
                 {{"mb_per_s", mb / sec}, {"rig_raw_mb_per_s", rig_mb_s}, {"groups", rr.summary.written},
                  {"dropped", rr.dropped}, {"note", "replay from PIZ EXR, so reading is included"}});
    }
    fs::remove_all(scratch);
  }
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  fmt::print("peak memory of the benchmark process: {:.0f} MB\n", usage.ru_maxrss / 1024.0);
  report.Finish();
  return 0;
}
