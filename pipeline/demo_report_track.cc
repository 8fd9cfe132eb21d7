#include "pipeline/demo_report_track.h"

#include <fmt/format.h>

#include <cmath>
#include <optional>
#include <sstream>

#include "core/calibration_files.h"
#include "core/camera_track.h"
#include "core/config.h"
#include "core/error.h"
#include "core/exr_read.h"
#include "core/sequence.h"
#include "core/tool_paths.h"

namespace fs = std::filesystem;

namespace vbl {
namespace {

double AngleDeg(const Mat3& a, const Mat3& b) { return RotationAngle(Transpose(a) * b) * 180 / kPi; }

double DistanceMm(const double* a, const double* b) {
  return 1e3 * std::sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) + (a[2] - b[2]) * (a[2] - b[2]));
}

// The alpha-weighted centroid of an RGBA image, with the coverage in pixels.
std::optional<Point2> AlphaCentroid(const ImageF& rgba) {
  double sx = 0, sy = 0, s = 0;
  for (int y = 0; y < rgba.height(); ++y)
    for (int x = 0; x < rgba.width(); ++x) {
      const double a = rgba(x, y, 3);
      sx += a * (x + 0.5);
      sy += a * (y + 0.5);
      s += a;
    }
  if (!(s >= 20)) return std::nullopt;  // too little of the object in frame to say
  return Point2{sx / s, sy / s};
}

std::optional<Mat3> RecordedProbeToWorld(const std::string& path) {
  for (const ExrPartInfo& part : ReadExrInfo(path).parts)
    for (const AttributeText& a : part.attributes) {
      if (a.name != "vbl:probe_to_world") continue;
      std::vector<double> v;
      std::istringstream in(a.value);
      for (double x; in >> x;) v.push_back(x);
      if (v.size() == 9) return Mat3::FromRowMajor(v.data());
    }
  return std::nullopt;
}

}  // namespace

std::vector<std::string> TrueSceneArgs(const fs::path& out, const fs::path& shot, const fs::path& true_shot) {
  fs::create_directories(true_shot / "calib");
  fs::copy_file(shot / "truth/calib/plate_camera.json", true_shot / "calib/plate_camera.json",
                fs::copy_options::overwrite_existing);
  const nlohmann::json answers = ParseJsonFile((shot / "truth/answers.json").string());
  GroundCalibration ground;
  const auto albedo = answers["plate"]["ground"]["albedo"].get<std::vector<double>>();
  for (int c = 0; c < 3; ++c) ground.albedo[c] = albedo[c];
  SaveGroundCalibration((true_shot / "calib/ground.json").string(), ground);
  std::vector<std::string> args = {"--shot", true_shot.string()};
  const nlohmann::json shot_file = ParseJsonFile((out / "shot.json").string());
  if (const auto ren = shot_file.value("render", nlohmann::json::object()); ren.contains("scene")) {
    // The scene file names its camera and ground relative to itself: beside the true calib/.
    fs::copy_file(out / ren["scene"].get<std::string>(), true_shot / "scene.json", fs::copy_options::overwrite_existing);
    args = {"--scene", (true_shot / "scene.json").string()};
  }
  if (fs::exists(shot / "truth/track/plate.chan")) {
    args.insert(args.end(), {"--camera-track", (shot / "truth/track/plate.chan").string(), "--rotation-order",
                             answers["move"].value("rotation_order", std::string("ZXY"))});
  }
  return args;
}

void AddTrackRows(const fs::path& out, const fs::path& shot, const nlohmann::json& answers, double sp,
                  std::vector<ReportRow>* rows) {
  if (!fs::exists(shot / "truth/track/plate.chan") || !answers.contains("move")) return;
  TrackReadOptions ro;
  ro.rotation_order = ParseRotationOrder(answers["move"].value("rotation_order", std::string("ZXY")));
  const CameraTrack truth = LoadCameraTrack((shot / "truth/track/plate.chan").string(), ro);
  if (fs::exists(shot / "track/plate.chan")) {
    const CameraTrack given = LoadCameraTrack((shot / "track/plate.chan").string(), ro);
    double mm = 0, deg = 0;
    for (const auto& [frame, pose] : truth.frames) {
      const CameraPose& g = given.At(frame);
      mm = std::max(mm, DistanceMm(g.position_m, pose.position_m));
      deg = std::max(deg, AngleDeg(g.camera_to_world, pose.camera_to_world));
    }
    rows->push_back({"track (input)", "the matchmove's camera track against the true one, worst frame: position", mm, "mm", NAN});
    rows->push_back({"track (input)", "the matchmove's camera track against the true one, worst frame: rotation", deg, "°", NAN});
  }
  // The maps' rotation: each records the probe pose it used.
  const auto rr = answers["rig"]["probe_to_plate"].get<std::vector<double>>();
  const Mat3 probe_to_plate = Mat3::FromRowMajor(rr.data());
  const SequencePattern env = SequencePattern::Parse((shot / "env/env.####.exr").string());
  double worst_map = -1;
  for (int f : env.FramesOnDisk()) {
    const auto used = RecordedProbeToWorld(env.PathFor(f));
    if (!used || !truth.frames.count(f)) continue;
    worst_map = std::max(worst_map, AngleDeg(*used, truth.At(f).camera_to_world * probe_to_plate));
  }
  if (worst_map >= 0) {
    rows->push_back({"preprocess", "maps' rotation (vbl:probe_to_world) against the true probe pose at each frame, worst frame",
                     worst_map, "°", 0.1 * sp});
  }
  // The object held in the world: its centroid in the run's beauty layer against a render
  // through the true calibration and track (alpha only: one BSDF sample, 4 camera samples).
  const SequencePattern beauty = SequencePattern::Parse((shot / "render/beauty.####.exr").string());
  const std::vector<int> frames = beauty.FramesOnDisk();
  const auto render = StageExecutable("render");
  if (frames.empty() || !render) return;
  const fs::path dir = out / "report/render/true_track";
  std::vector<std::string> args = {"--env", (shot / "env/env.####.exr").string(), "--plate", (shot / "plate/plate.####.exr").string(), "--out", dir.string(), "--no-previews",
                                   "--estimator", "brdf", "--mis-brdf", "1", "--spp", "4", "--log-level", "warn",
                                   "--frames", fmt::format("{}-{}", frames.front(), frames.back())};
  const std::vector<std::string> scene = TrueSceneArgs(out, shot, out / "report/render/true_calibration");
  args.insert(args.end(), scene.begin(), scene.end());
  if (RunProcess(*render, args) != 0) Fail("report: vbl-render along the true track failed");
  const SequencePattern true_beauty = SequencePattern::Parse((dir / "beauty.####.exr").string());
  double worst = -1, sq = 0;
  int worst_frame = 0, n = 0;
  for (int f : frames) {
    const auto a = AlphaCentroid(ReadExr(beauty.PathFor(f)).pixels);
    const auto b = AlphaCentroid(ReadExr(true_beauty.PathFor(f)).pixels);
    if (!a || !b) continue;
    const double d = std::hypot(a->x - b->x, a->y - b->y);
    sq += d * d;
    ++n;
    if (d > worst) {
      worst = d;
      worst_frame = f;
    }
  }
  if (n > 0) {
    // The RMS is what the chain holds the object to; the worst frame shows the track's own jitter
    // (a solve's per-frame noise moves the object by as much, and nothing downstream can undo it).
    rows->push_back({"render", "object's projected centroid against a render through the true calibration and track, RMS over frames",
                     std::sqrt(sq / n), "px", 0.5});
    rows->push_back({"render", fmt::format("the same, worst frame ({})", worst_frame), worst, "px", NAN});
  }
}

}  // namespace vbl
