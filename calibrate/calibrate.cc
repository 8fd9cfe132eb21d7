#include "calibrate/calibrate.h"

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <opencv2/imgproc.hpp>
#include <spdlog/spdlog.h>

#include <filesystem>

#include "calibrate/color_clf.h"
#include "calibrate/exposure_ratio.h"
#include "calibrate/photon_transfer.h"
#include "calibrate/registration.h"
#include "core/atomic_file.h"
#include "core/ball_edge_fit.h"
#include "core/ball_finder.h"
#include "core/color_space.h"
#include "core/config.h"
#include "core/calibration_files.h"
#include "core/error.h"
#include "core/exr_read.h"
#include "core/raw_format.h"
#include "core/rgb_frame.h"
#include "core/sanitize.h"
#include "core/sequence.h"

namespace fs = std::filesystem;

namespace vbl::calibrate {
namespace {

ImageU32 ReadRaw(const std::string& path) {
  ExrImage img = ReadExr(path);
  if (!img.is_uint || img.uint_pixels.channels() != 1) {
    Fail("{}: expected one UINT channel of raw sensor data", path);
  }
  return std::move(img.uint_pixels);
}

std::vector<ImageU32> ReadSequence(const std::string& pattern_text) {
  const SequencePattern pattern = SequencePattern::Parse(pattern_text);
  std::vector<ImageU32> frames;
  for (int f : pattern.FramesOnDisk()) frames.push_back(ReadRaw(pattern.PathFor(f)));
  return frames;
}

std::string SensorId(int k) { return "sensor" + std::to_string(k); }

// The ball at its reference position: ball/sensor<k>.exr, one frame, or ball/sensor<k>.####.exr,
// a still sequence whose frames are summed (the dimmest sensor's exposure ratio and the edge fit
// gain the photons). Frames of another size fail naming the file.
struct BallCapture {
  std::string path;  // what messages name
  ImageU32 sum;      // of `frames` frames, DN
  int frames = 0;
  ImageU32 first;    // one frame as recorded (saturation is read from it)
};

BallCapture ReadBall(const CaptureFolder& cap, int k) {
  BallCapture b;
  const fs::path single = fs::path(cap.dir) / "ball" / (SensorId(k) + ".exr");
  const SequencePattern pattern = SequencePattern::Parse((fs::path(cap.dir) / "ball" / (SensorId(k) + ".####.exr")).string());
  const std::vector<int> frames = pattern.FramesOnDisk();
  if (fs::exists(single) && !frames.empty()) {
    Fail("{}: both {} and {} ({} frames): which is the ball? remove one", cap.dir, single.string(), pattern.text(),
         frames.size());
  }
  if (fs::exists(single)) {
    b.path = single.string();
    b.first = ReadRaw(b.path);
    b.sum = b.first;
    b.frames = 1;
    return b;
  }
  if (frames.empty()) Fail("{}: no ball capture (neither {} nor {})", cap.dir, single.string(), pattern.text());
  b.path = pattern.text();
  for (int f : frames) {
    const std::string path = pattern.PathFor(f);
    ImageU32 raw = ReadRaw(path);
    if (b.frames == 0) {
      b.first = raw;
      b.sum = std::move(raw);
    } else {
      if (raw.width() != b.sum.width() || raw.height() != b.sum.height()) {
        Fail("{}: {}x{}, but the ball's first frame is {}x{}", path, raw.width(), raw.height(), b.sum.width(), b.sum.height());
      }
      for (int y = 0; y < raw.height(); ++y)
        for (int x = 0; x < raw.width(); ++x) b.sum(x, y) += raw(x, y);
    }
    ++b.frames;
  }
  return b;
}

// A luminance image of a raw Bayer frame: black subtracted, then a 3x3 binomial filter, which
// weighs the four filter colours of every 2x2 cell alike and keeps pixel positions unshifted.
// `scale` turns a sum of still frames into one frame's levels.
ImageF CfaLuminance(const ImageU32& raw, double black, double scale = 1) {
  const int w = raw.width(), h = raw.height();
  ImageF out(w, h, 3);
  const int k[3] = {1, 2, 1};
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      double s = 0, ws = 0;
      for (int j = -1; j <= 1; ++j)
        for (int i = -1; i <= 1; ++i) {
          const int xx = std::clamp(x + i, 0, w - 1), yy = std::clamp(y + j, 0, h - 1);
          const double wgt = k[i + 1] * k[j + 1];
          s += wgt * (double(raw(xx, yy)) - black);
          ws += wgt;
        }
      const float v = float(std::max(0.0, scale * s / ws));
      out(x, y, 0) = out(x, y, 1) = out(x, y, 2) = v;
    }
  return out;
}

RigCalibration LoadOrNewRig(const std::string& path, int sensors) {
  RigCalibration rig;
  if (fs::exists(path)) {
    rig = LoadRigCalibration(path);
    if (int(rig.sensors.size()) != sensors) {
      Fail("{}: has {} sensors but the captures have {}", path, rig.sensors.size(), sensors);
    }
  } else {
    for (int k = 0; k < sensors; ++k) {
      SensorCalibration s;
      s.id = SensorId(k);
      rig.sensors.push_back(s);
    }
  }
  return rig;
}

std::string ReportOf(const std::string& path) {
  if (!fs::exists(path)) return "{}";
  const auto j = ParseJsonFile(path);
  return j.contains("report") ? j["report"].dump() : std::string("{}");
}

// Exposure ratios against the reference, from the ball frames: each sensor against every
// brighter one whose ratio is known (the brighter one selects the pixels), combined by their
// errors. Chaining neighbours alone compounds errors, and fails where two neighbours share
// too little (a dim sensor sees only the sun, and the next brighter one clips all of it);
// through the homographies when the rig is registered.
void UpdateExposureRatios(RigCalibration& rig, const std::vector<BallCapture>& balls, nlohmann::json& report) {
  const auto levels = [&](std::size_t k) {
    const auto& s = rig.sensors[k];
    return SensorLevels{s.black_level_dn, s.gain_dn_per_e, s.read_noise_e, s.saturation_dn, balls[k].frames};
  };
  std::vector<double> variance(rig.sensors.size(), 0.0);
  rig.sensors[0].exposure_ratio = 1;
  for (std::size_t k = 1; k < rig.sensors.size(); ++k) {
    std::vector<RatioLink> links;
    std::vector<std::string> why;
    nlohmann::json against = nlohmann::json::array();
    for (std::size_t j = 0; j < k; ++j) {
      // Reference pixel of sensor j -> scene (reference sensor) -> sensor k.
      const Mat3 to_sensor = Inverse(rig.sensors[k].homography_to_reference) * rig.sensors[j].homography_to_reference;
      try {
        const RatioEstimate r = EstimateExposureRatio(balls[j].sum, levels(j), balls[k].sum, levels(k), to_sensor);
        links.push_back({rig.sensors[j].exposure_ratio, variance[j], r});
        against.push_back({{"sensor", rig.sensors[j].id},
                           {"ratio", r.ratio},
                           {"rel_std_error", r.std_error / r.ratio},
                           {"blocks", r.blocks},
                           {"rejected", r.rejected}});
      } catch (const Error& e) {
        why.push_back(fmt::format("against {}: {}", rig.sensors[j].id, e.what()));
      }
    }
    if (links.empty()) Fail("{}: {}", rig.sensors[k].id, fmt::join(why, "; "));
    const CombinedRatio c = CombineRatioLinks(links);
    rig.sensors[k].exposure_ratio = c.ratio;
    variance[k] = c.variance;
    report[k]["ratio_rel_std_error"] = std::sqrt(c.variance) / c.ratio;
    report[k]["ratio_against"] = against;
  }
}

std::vector<BallCapture> ReadBalls(const CaptureFolder& cap) {
  std::vector<BallCapture> balls;
  for (int k = 0; k < cap.sensors; ++k) balls.push_back(ReadBall(cap, k));
  return balls;
}

}  // namespace

CaptureFolder OpenCaptureFolder(const std::string& dir) {
  CaptureFolder c;
  c.dir = dir;
  if (!fs::is_directory(dir)) Fail("{}: no such capture folder", dir);
  while (fs::exists(fs::path(dir) / "dark" / fmt::format("sensor{}.0001.exr", c.sensors))) ++c.sensors;
  if (c.sensors == 0) Fail("{}: no dark frames (dark/sensor0.0001.exr) found", dir);
  return c;
}

// The rig's CFA and bit depth from its frames' own metadata (every dark frame must agree); a
// rig file written before says the same or the frames are refused. Neither saying it is an
// error: no default pattern stands in.
void TakeRawFormat(const CaptureFolder& cap, bool rig_file_existed, const std::string& rig_out, RigCalibration* rig) {
  RawFormat found;
  std::string from;
  for (int k = 0; k < cap.sensors; ++k) {
    const SequencePattern darks = SequencePattern::Parse((fs::path(cap.dir) / "dark" / (SensorId(k) + ".####.exr")).string());
    for (int f : darks.FramesOnDisk()) {
      const std::string path = darks.PathFor(f);
      const RawFormat r = RawFormatOf(ReadExrInfo(path).parts.at(0), path);
      if (r.cfa.empty() || r.bits == 0) {
        if (rig_file_existed) continue;  // the rig file says it
        Fail("{}: frame {}: no vbl:cfa / vbl:bits: the frame does not say its CFA and bit depth; write them in {} (cfa, bits)",
             path, f, rig_out);
      }
      if (from.empty()) {
        found = r;
        from = path;
      } else if (r.cfa != found.cfa || r.bits != found.bits) {
        Fail("{}: frame {}: {} {}-bit, but {} is {} {}-bit", path, f, r.cfa, r.bits, from, found.cfa, found.bits);
      }
    }
  }
  if (from.empty()) return;
  if (rig_file_existed) {
    CheckRawFormat(found, *rig, from, 1, rig_out);
  }
  rig->cfa = found.cfa;
  rig->bits = found.bits;
}

nlohmann::json RunSensors(const CaptureFolder& cap, const std::string& rig_out) {
  const bool existed = fs::exists(rig_out);
  RigCalibration rig = LoadOrNewRig(rig_out, cap.sensors);
  TakeRawFormat(cap, existed, rig_out, &rig);
  nlohmann::json report = nlohmann::json::array();
  std::vector<BallCapture> balls;
  for (int k = 0; k < cap.sensors; ++k) {
    const std::string id = SensorId(k);
    const auto darks = ReadSequence((fs::path(cap.dir) / "dark" / (id + ".####.exr")).string());
    std::vector<FramePair> flats;
    for (int j = 0; j < 100; ++j) {
      const auto level = fs::path(cap.dir) / "flat" / fmt::format("{}_level{:02d}.####.exr", id, j);
      if (!fs::exists(SequencePattern::Parse(level.string()).PathFor(1))) break;
      auto frames = ReadSequence(level.string());
      if (frames.size() < 2) Fail("{}: flat level {} has {} frame(s); photon transfer needs pairs", id, j, frames.size());
      flats.push_back({std::move(frames[0]), std::move(frames[1])});
    }
    balls.push_back(ReadBall(cap, k));
    const PhotonTransfer pt = FitPhotonTransfer(id, darks, flats, {&balls.back().first}, rig.bits);
    SensorCalibration& s = rig.sensors[std::size_t(k)];
    s.id = id;
    s.black_level_dn = pt.black_level_dn;
    s.gain_dn_per_e = pt.gain_dn_per_e;
    s.read_noise_e = pt.read_noise_e;
    s.saturation_dn = pt.saturation_dn;
    int used = 0;
    for (const auto& l : pt.levels) used += l.used;
    report.push_back({{"sensor", id},
                      {"levels_used", used},
                      {"levels", pt.levels.size()},
                      {"variance_fit_rms", pt.fit_rms}});
  }
  UpdateExposureRatios(rig, balls, report);
  nlohmann::json full = nlohmann::json::parse(ReportOf(rig_out));
  full["sensors"] = report;
  SaveRigCalibration(rig_out, rig, full.dump());
  return full["sensors"];
}

nlohmann::json RunRegister(const CaptureFolder& cap, const std::string& rig_file,
                           const RegisterOptions& o) {
  RigCalibration rig = LoadOrNewRig(rig_file, cap.sensors);
  std::vector<Corners> corners;
  for (int k = 0; k < cap.sensors; ++k) {
    const std::string path = (fs::path(cap.dir) / "checkerboard" / (SensorId(k) + ".exr")).string();
    corners.push_back(FindCheckerboard(ReadRaw(path), rig.sensors[std::size_t(k)].black_level_dn, o.cols, o.rows, path));
  }
  nlohmann::json report = nlohmann::json::array();
  for (int k = 0; k < cap.sensors; ++k) {
    const Homography h = FitHomography(corners[std::size_t(k)], corners[0], SensorId(k));
    rig.sensors[std::size_t(k)].homography_to_reference = h.sensor_to_reference;
    report.push_back({{"sensor", SensorId(k)},
                      {"corners", corners[std::size_t(k)].points.size()},
                      {"rms_px", h.rms_px},
                      {"model", h.model},
                      {"perspective_f", h.perspective_f}});
  }
  // With the sensors registered, the exposure ratios can compare the same scene patches.
  nlohmann::json full = nlohmann::json::parse(ReportOf(rig_file));
  if (full.contains("sensors") && full["sensors"].size() == rig.sensors.size()) {
    UpdateExposureRatios(rig, ReadBalls(cap), full["sensors"]);
  }
  full["register"] = report;
  SaveRigCalibration(rig_file, rig, full.dump());
  return report;
}

nlohmann::json RunProbe(const CaptureFolder& cap, const std::string& rig_file,
                        const std::string& probe_out, const ProbeOptions& o) {
  const RigCalibration rig = LoadRigCalibration(rig_file);
  const int k = o.reference_sensor;
  const BallCapture ball = ReadBall(cap, k);
  const std::string& path = ball.path;
  const ImageU32& raw = ball.sum;
  const double black = ball.frames * rig.sensors[std::size_t(k)].black_level_dn;
  // One frame's levels (the ball finder's thresholds are in them), with the sum's noise.
  const double per_frame = 1.0 / ball.frames;
  const ImageF lum = CfaLuminance(raw, black, per_frame);
  // Coarse: Hough circles on the log image at a quarter of the size.
  cv::Mat small(raw.height(), raw.width(), CV_32F);
  double mx = 0;
  for (int y = 0; y < raw.height(); ++y)
    for (int x = 0; x < raw.width(); ++x) {
      const float v = std::log1p(lum(x, y, 0));
      small.at<float>(y, x) = v;
      mx = std::max(mx, double(v));
    }
  cv::Mat s8;
  cv::resize(small, small, cv::Size(), 0.25, 0.25, cv::INTER_AREA);
  small.convertTo(s8, CV_8U, 255.0 / std::max(mx, 1e-9));
  cv::medianBlur(s8, s8, 5);
  std::vector<cv::Vec3f> circles;
  const int min_dim = std::min(s8.cols, s8.rows);
  cv::HoughCircles(s8, circles, cv::HOUGH_GRADIENT, 1, min_dim, 60, 20, min_dim / 8, min_dim / 2);
  if (circles.empty()) Fail("{}: no ball (circle) found", path);
  MirrorBall guess;
  guess.cx = 4 * circles[0][0] + 2;
  guess.cy = 4 * circles[0][1] + 2;
  guess.radius = 4 * circles[0][2];
  // Fine: the edge fit (core/ball_finder.h), twice, re-centred on the first answer.
  TrackerOptions t;
  t.search_px = 12;
  t.prior_px = 4;  // the departure scan starts 12 px out: the Hough guess is a few pixels off
  t.edge_model = false;  // a mosaic's luminance carries the CFA across the edge (ball_edge_fit.h)
  // The flat-inside rule alone first: on a mosaic's luminance the departure rule's rays were
  // measured 0.5 px off on the tiny fixture's 100 px ball (0.06 with flat insides only); where
  // too few rays have a flat inside (a real rim), the departure rule joins in.
  t.departure = 0;
  BallFit fit = FindBall(lum.view(), guess, t);
  if (!fit.found) {
    t.departure = TrackerOptions{}.departure;
    fit = FindBall(lum.view(), guess, t);
  }
  if (fit.found) {
    guess.cx = fit.cx;
    guess.cy = fit.cy;
    guess.radius = fit.radius;
    t.search_px = 4;
    t.prior_px = 1.3;
    fit = FindBall(lum.view(), guess, t);
  }
  if (!fit.found) Fail("{}: the ball's edge was not found: {}", path, fit.why);
  // Finest: the edge model (core/ball_edge_fit.h) on the mosaic's green sites, where the ball
  // is big enough for it: the sites are half the pixels, so it needs a bigger ball than on a
  // demosaiced image (measured, rays -> model: 280 px 0.35 -> 0.36, 360 px 0.31 -> 0.22, 440 px
  // 0.26 -> 0.09; test FitsALargeBallOnTheMosaicsGreenSites).
  constexpr double kMosaicEdgeModelMinRadius = 320;
  std::string method = "rays";
  const double rays_cx = fit.cx, rays_cy = fit.cy, rays_radius = fit.radius;
  if (fit.radius >= kMosaicEdgeModelMinRadius) {
    ImageF mosaic(raw.width(), raw.height(), 1);
    for (int y = 0; y < raw.height(); ++y)
      for (int x = 0; x < raw.width(); ++x) mosaic(x, y) = float(per_frame * (double(raw(x, y)) - black));
    EdgeFitOptions e;
    e.green_parity = rig.cfa[0] == 'G' ? 0 : 1;
    const EdgeFit edge = FitBallEdge(mosaic.view(), fit.cx, fit.cy, fit.radius, e);
    if (edge.ok) {
      fit.cx = edge.cx, fit.cy = edge.cy, fit.radius = edge.radius;
      method = "edge model, green sites";
    } else {
      spdlog::warn("{}: the edge model did not converge ({}); the rays' circle is kept", path, edge.why);
    }
  }
  ProbeCalibration c;
  c.width = raw.width();
  c.height = raw.height();
  c.ball.cx = fit.cx;
  c.ball.cy = fit.cy;
  c.ball.radius = fit.radius;
  if (o.camera == "perspective") {
    if (!(o.distance_radii > 1)) Fail("--distance-radii {} must be > 1 for a perspective camera", o.distance_radii);
    c.ball.distance = o.distance_radii;
  }
  c.probe_to_world = RotationY(o.yaw_deg * kPi / 180) * RotationX(o.pitch_deg * kPi / 180);
  if (!(o.reflectance > 0 && o.reflectance <= 1)) Fail("the ball's reflectance is required (its spec sheet; chrome 0.6-0.8), got {}", o.reflectance);
  c.reflectance = o.reflectance;
  SaveProbeCalibration(probe_out, c);
  return {{"center_px", {fit.cx, fit.cy}},
          {"radius_px", fit.radius},
          {"edge_points", fit.edge_points},
          {"edge_rms_px", fit.rms_px},
          {"method", method},
          {"rays_center_px", {rays_cx, rays_cy}},
          {"rays_radius_px", rays_radius},
          {"hough", {guess.cx, guess.cy, guess.radius}}};
}

nlohmann::json RunColor(const ColorOptions& o, const std::string& color_out) {
  const CameraCalibration camera = LoadCameraCalibration(o.camera);
  const SequencePattern env = SequencePattern::Parse(o.env);
  const SequencePattern plate = SequencePattern::Parse(o.plate);
  const FramePlan plan = PlanFrames(plate, o.frames.Resolve(plate), o.frames.policy());
  const std::optional<CameraTrack> track = o.camera_track.Load();
  if (track) {
    for (const FrameSource& f : plan.frames) track->At(f.frame);  // every frame there, before any work
  }
  std::vector<Correspondence> all;
  for (const FrameSource& f : plan.frames) {
    const std::string env_path = env.PathFor(f.frame);
    // RGB both, the map 2:1 and the plate the camera's size: checked before decoding (EXR).
    const RgbFrame e = ReadRgbFrame(env_path, f.frame, [&](int w, int h, bool rgb) {
      if (!rgb) Fail("{}: frame {}: the map must be RGB", env_path, f.frame);
      if (w != 2 * h) Fail("{}: frame {}: the map is {}x{}, not a 2:1 lat-long map", env_path, f.frame, w, h);
    }, "", /*convert=*/false);  // the probe camera's own RGB: what the fit takes to the working space
    const RgbFrame p = ReadRgbFrame(f.path, f.frame, [&](int w, int h, bool rgb) {
      if (!rgb) Fail("{}: frame {}: the plate must be RGB", f.path, f.frame);
      if (w != camera.width || h != camera.height) {
        Fail("{}: frame {}: the plate is {}x{}, expected {}x{}", f.path, f.frame, w, h, camera.width, camera.height);
      }
    }, o.plate_space);
    const CameraCalibration frame_camera = track ? CameraAtPose(camera, track->At(f.frame)) : camera;
    auto c = CollectCorrespondences(p.pixels.view(), e.pixels.view(), frame_camera, o.correspondences);
    all.insert(all.end(), c.begin(), c.end());
  }
  if (o.max_correspondences > 0 && all.size() > o.max_correspondences) {
    const std::size_t step = (all.size() + o.max_correspondences - 1) / o.max_correspondences;
    std::vector<Correspondence> thinned;
    for (std::size_t i = 0; i < all.size(); i += step) thinned.push_back(all[i]);
    all.swap(thinned);
  }
  ColorFitReport r;
  const ColorTransform t = FitColor(all, o.fit, &r);
  SaveColorTransform(color_out, t);
  WriteColorClf((std::filesystem::path(color_out).parent_path() / "color.clf").string(), t);
  // The report goes into the file too, for people (the reader ignores it).
  nlohmann::json j = ParseJsonFile(color_out);
  j["report"] = {{"correspondences", r.correspondences},
                 {"held_out", r.held_out},
                 {"rms_residual", r.rms_residual},
                 {"median_residual", r.median_residual},
                 {"delta_e2000_median", r.delta_e_median},
                 {"delta_e2000_p95", r.delta_e_p95},
                 {"condition_number", r.condition_number},
                 {"seconds", r.seconds},
                 {"ceres", r.summary}};
  WriteTextAtomically(color_out, j.dump(2) + "\n");
  return j["report"];
}

}  // namespace vbl::calibrate
