// `vbl run`'s planning: the shot file read and checked, its steps and their arguments, inputs
// and outputs (pipeline/shot_run.h).
#include "pipeline/shot_run.h"

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <optional>
#include <set>

#include "core/atomic_file.h"
#include "core/camera_track.h"
#include "core/config.h"
#include "core/error.h"
#include "core/sequence.h"
#include "core/tool_paths.h"

namespace fs = std::filesystem;

namespace vbl {

const std::vector<std::string>& ShotStepNames() {
  static const std::vector<std::string> names = {"record", "calibrate", "capture", "preprocess", "color", "preprocess-color", "ground", "render"};
  return names;
}

namespace {

// A step with its name, executable and log line; the rest is filled in by its planner.
ShotStep NewStep(std::string name, std::string stage, std::string what) {
  ShotStep s;
  s.name = std::move(name);
  s.stage = std::move(stage);
  s.what = std::move(what);
  return s;
}

std::vector<std::string> ExtraArgs(ConfigNode& n) {
  return n.Optional<std::vector<std::string>>("args", {});
}

// Every regular file under `dir`, sorted (the inputs of a calibration step).
std::vector<std::string> FilesUnder(const fs::path& dir) {
  std::vector<std::string> files;
  if (!fs::is_directory(dir)) return files;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  return files;
}

std::vector<std::string> SequenceFiles(const std::string& pattern) {
  const SequencePattern p = SequencePattern::Parse(pattern);
  std::vector<std::string> files;
  for (int f : p.FramesOnDisk()) files.push_back(p.PathFor(f));
  return files;
}

// A section that may be false (left out) or an object; returns whether the step runs.
bool Section(ConfigNode& root, const std::string& key, std::optional<ConfigNode>* node) {
  static const nlohmann::json kEmpty = nlohmann::json::object();  // a section not given: defaults
  if (!root.Has(key)) {
    *node = ConfigNode(kEmpty, root.file(), root.pointer() + "/" + key);
    return true;
  }
  const nlohmann::json& v = root.json()[key];
  if (v.is_boolean()) {
    root.Allow(key);
    if (v.get<bool>()) *node = ConfigNode(kEmpty, root.file(), root.pointer() + "/" + key);
    return v.get<bool>();
  }
  *node = root.Object(key);
  return true;
}

// A rig whose sensors replay <folder>/raw/<sensor>.####.exr (sensor ids from the files there),
// written only when its content changes (so the record step's record stays valid).
// The rig file that replays the shot's raw frames through the recorder: one replay: sensor per
// sequence in raw/.
std::string ReplayRigText(const fs::path& folder) {
  std::set<std::string> ids;
  if (fs::is_directory(folder / "raw")) {
    for (const auto& e : fs::directory_iterator(folder / "raw")) {
      const std::string name = e.path().filename().string();
      const auto dot = name.find('.');
      if (e.is_regular_file() && name[0] != '.' && dot != std::string::npos && name.size() > 4 &&
          name.compare(name.size() - 4, 4, ".exr") == 0) {
        ids.insert(name.substr(0, dot));
      }
    }
  }
  if (ids.empty()) Fail("{}/raw: no raw sensor frames to replay", folder.string());
  nlohmann::json sensors = nlohmann::json::array();
  for (const auto& id : ids) {
    sensors.push_back({{"id", id}, {"acquisition", {{"source", "replay:" + (folder / "raw" / (id + ".####.exr")).string()}}}});
  }
  return nlohmann::json{{"schema", "vbl.rig/1"}, {"sensors", sensors}}.dump(2) + "\n";
}


void RequireSequence(const std::string& pattern, const std::string& why) {
  if (SequenceFiles(pattern).empty()) Fail("{}: no frames on disk ({})", pattern, why);
}

}  // namespace

ShotPlan PlanShot(const ShotRunOptions& o) {
  ConfigFile file(o.shot_file, "vbl.shot", 1);
  ConfigNode& r = file.root();
  const fs::path base = fs::absolute(o.shot_file).parent_path();
  const std::string folder_field = r.Required<std::string>("folder");
  const fs::path folder = (base / folder_field).lexically_normal();
  if (!fs::is_directory(folder)) r.FailAt("folder", fmt::format("{}: no such folder", folder.string()));
  std::string frames = o.frames.empty() ? r.Optional<std::string>("frames", "") : o.frames;
  if (!frames.empty()) {
    try {
      ParseFrameRange(frames);
    } catch (const Error& e) {
      r.FailAt("frames", e.what());
    }
  }
  const std::string F = folder.string();
  auto frame_args = [&](std::vector<std::string> a) {
    if (!frames.empty()) a.insert(a.end(), {"--frames", frames});
    if (o.force) a.push_back("--force");
    return a;
  };
  ShotPlan plan;
  plan.folder = F;
  plan.frames = frames;
  std::optional<ConfigNode> cal, cap, pre, col, ren;
  const bool do_cal = Section(r, "calibrate", &cal), do_cap = Section(r, "capture", &cap),
             do_pre = Section(r, "preprocess", &pre), do_col = Section(r, "color", &col),
             do_ren = Section(r, "render", &ren);

  const bool plate_captures = fs::is_directory(folder / "calib" / "plate");
  // The ground chart's spec: its corners, square and white's reflectance (the ground step
  // measures the ground's albedo against it).
  struct {
    int cols = 0, rows = 0;
    double square_m = 0, white = 0;
  } chart;
  if (do_cal) {
    ShotStep s = NewStep("calibrate", "calibrate", "calibrate sensors, registration, the ball, the plate camera and the rig");
    // What the rig owner knows from the spec sheets: required, never a default that happens to
    // be right.
    const double reflectance = cal->RequiredNumber("ball_reflectance", 0.01, 1.0);
    s.args = {"all", "--shot", F, "--reflectance", fmt::format("{}", reflectance), "--camera-model",
              cal->Choice("probe_camera", "orthographic", {"orthographic", "perspective"})};
    if (cal->Has("distance_radii")) s.args.insert(s.args.end(), {"--distance-radii", fmt::format("{}", cal->RequiredNumber("distance_radii", 1.0001, 1e9))});
    // Without the plate camera's captures the probe's pose comes from yaw and pitch.
    if (cal->Has("yaw_deg") || cal->Has("pitch_deg")) {
      s.args.insert(s.args.end(), {"--yaw-deg", fmt::format("{}", cal->Number("yaw_deg", 0, -360, 360)), "--pitch-deg",
                                   fmt::format("{}", cal->Number("pitch_deg", 0, -90, 90))});
    }
    if (plate_captures) {
      ConfigNode gc = cal->Object("ground_chart");
      chart.cols = gc.Integer("cols", 9, 3, 100);
      chart.rows = gc.Integer("rows", 6, 3, 100);
      chart.square_m = gc.RequiredNumber("square_m", 1e-3, 100);
      chart.white = gc.RequiredNumber("white_reflectance", 0.01, 1.0);
      s.args.insert(s.args.end(), {"--chart-cols", std::to_string(chart.cols), "--chart-rows", std::to_string(chart.rows),
                                   "--chart-square-m", fmt::format("{}", chart.square_m)});
      if (cal->Has("view_board")) {
        ConfigNode board = cal->Object("view_board");
        s.args.insert(s.args.end(), {"--view-cols", std::to_string(board.Integer("cols", 9, 3, 100)), "--view-rows",
                                     std::to_string(board.Integer("rows", 6, 3, 100))});
      }
    }
    if (const auto r = cal->Maybe<std::vector<double>>("probe_to_plate")) {
      if (r->size() != 9) cal->FailAt("probe_to_plate", "expected a rotation, 9 numbers row by row");
      s.args.push_back("--probe-to-plate");
      for (double v : *r) s.args.push_back(fmt::format("{}", v));
    }
    for (const auto& a : ExtraArgs(*cal)) s.args.push_back(a);
    for (const char* sub : {"dark", "flat", "checkerboard", "ball"}) {
      const auto files = FilesUnder(folder / "calib" / sub);
      if (files.empty()) Fail("{}: no calibration captures in calib/{}/ (needed by the calibrate step)", F, sub);
      s.inputs.insert(s.inputs.end(), files.begin(), files.end());
    }
    for (const char* sub : {"plate", "lights"}) {
      const auto files = FilesUnder(folder / "calib" / sub);
      s.inputs.insert(s.inputs.end(), files.begin(), files.end());
    }
    s.outputs = {F + "/calib/rig.json", F + "/calib/probe.json"};
    if (plate_captures) s.outputs.push_back(F + "/calib/plate_camera.json");
    plan.steps.push_back(s);
  }
  const std::string rig = F + "/calib/rig.json", probe = F + "/calib/probe.json";
  if (do_cap) {
    std::string raw = F + "/raw/{sensor}.####.exr";
    if (cap->Optional<bool>("replay", false)) {
      // The raw frames played back through the recorder (the path a camera's frames take), into
      // recorded/, which the merge then reads.
      const fs::path replay_rig = folder / ".vbl-run" / "replay_rig.json";
      ShotStep rec = NewStep("record", "capture", "replay the raw frames through the recorder");
      rec.generated.emplace_back(replay_rig.string(), ReplayRigText(folder));
      rec.args = {"record", "--rig", replay_rig.string(), "--out", F + "/recorded", "--full-speed"};
      rec.inputs = FilesUnder(folder / "raw");
      rec.inputs.push_back(replay_rig.string());
      rec.outputs = {F + "/recorded/record.json"};
      plan.steps.insert(plan.steps.begin(), rec);
      raw = F + "/recorded/{sensor}.####.exr";
    }
    ShotStep s = NewStep("capture", "capture", "merge the raw sensor frames to HDR");
    s.args = frame_args({"merge", "--rig", rig, "--raw", raw, "--output", F + "/hdr/probe.####.exr"});
    for (const auto& a : ExtraArgs(*cap)) s.args.push_back(a);
    if (!do_cal && !fs::exists(rig)) Fail("{}: missing (the calibrate step is off)", rig);
    if (FilesUnder(folder / "raw").empty()) Fail("{}/raw: no raw sensor frames (needed by the capture step)", F);
    plan.steps.push_back(s);
  } else if (do_pre) {
    RequireSequence(F + "/hdr/probe.####.exr", "the capture step is off");
  }
  const std::string plate = F + "/plate/plate.####.exr";
  // A moving rig: the plate camera's track (the matchmove's), for the maps (the probe turns
  // with the rig) and the render.
  std::vector<std::string> track_args;
  if (r.Has("track")) {
    ConfigNode t = r.Object("track");
    const std::string file = (folder / t.Required<std::string>("file")).string();
    if (!fs::is_regular_file(file)) t.FailAt("file", fmt::format("{}: no such camera track", file));
    track_args = {"--camera-track", file};
    const std::string order = t.Optional<std::string>("rotation_order", "ZXY");
    try {
      track_args.insert(track_args.end(), {"--rotation-order", RotationOrderName(ParseRotationOrder(order))});
    } catch (const Error& e) {
      t.FailAt("rotation_order", e.what());
    }
    if (t.Has("fps")) track_args.insert(track_args.end(), {"--track-fps", fmt::format("{}", t.Number("fps", 0, 1e-3, 1000))});
    if (t.Has("start_frame")) {
      track_args.insert(track_args.end(), {"--track-start-frame", std::to_string(t.Integer("start_frame", 1, -1000000, 1000000))});
    }
    if (t.Has("camera")) track_args.insert(track_args.end(), {"--track-camera", t.Required<std::string>("camera")});
  }
  // preprocess: the probe's rotation per frame from the track and the rig's rotation.
  auto preprocess_track = [&](std::vector<std::string> a) {
    if (track_args.empty()) return a;
    a.insert(a.end(), track_args.begin(), track_args.end());
    a.insert(a.end(), {"--plate-camera", F + "/calib/plate_camera.json"});
    return a;
  };
  if (do_pre) {
    if (!do_cal && !fs::exists(probe)) Fail("{}: missing (the calibrate step is off)", probe);
    const std::string out = do_col ? F + "/env_nocolor/env.####.exr" : F + "/env/env.####.exr";
    ShotStep s = NewStep("preprocess", "preprocess",
                         do_col ? "mirror ball to lat-long, no colour yet (for the colour fit)" : "mirror ball to lat-long");
    s.args = preprocess_track(frame_args({"--input", F + "/hdr/probe.####.exr", "--probe", probe, "--no-color", "--output", out}));
    for (const auto& a : ExtraArgs(*pre)) s.args.push_back(a);
    plan.steps.push_back(s);
  }
  if (do_col) {
    if (!do_pre) Fail("{}: /color needs the preprocess step (the fit reads its maps without colour)", o.shot_file);
    RequireSequence(plate, "the colour fit's target");
    const std::string camera_field = col->Optional<std::string>("camera", "calib/plate_camera.json");
    const std::string camera = (folder / camera_field).string();
    if (!fs::exists(camera) && !(do_cal && plate_captures && camera_field == "calib/plate_camera.json")) {
      col->FailAt("camera", fmt::format("{}: no such plate camera file (and no calib/plate/ captures for the calibrate step to make it)", camera));
    }
    ShotStep s = NewStep("color", "calibrate", "fit the colour transform to the plate (Ceres)");
    s.args = {"color", "--env", F + "/env_nocolor/env.####.exr", "--plate", plate, "--camera", camera,
              "--color", F + "/calib/color.json", "--loss", col->Choice("loss", "cauchy", {"cauchy", "huber", "none"})};
    s.args.insert(s.args.end(), track_args.begin(), track_args.end());
    for (const auto& a : ExtraArgs(*col)) s.args.push_back(a);
    s.inputs = {camera};
    if (!track_args.empty()) s.inputs.push_back(track_args[1]);
    s.input_sequences = {F + "/env_nocolor/env.####.exr", plate};
    s.outputs = {F + "/calib/color.json"};
    plan.steps.push_back(s);
    ShotStep p = NewStep("preprocess-color", "preprocess", "mirror ball to colour-matched lat-long maps");
    p.args = preprocess_track(frame_args({"--input", F + "/hdr/probe.####.exr", "--probe", probe, "--color",
                                          F + "/calib/color.json", "--output", F + "/env/env.####.exr"}));
    for (const auto& a : ExtraArgs(*pre)) p.args.push_back(a);
    plan.steps.push_back(p);
  }
  // The shadow catcher: the user's albedo, or estimated from the plate's ground pixels.
  std::optional<ConfigNode> gro;
  const bool do_gro = Section(r, "ground", &gro);
  const std::string ground_file = F + "/calib/ground.json";
  const std::string plate_camera = F + "/calib/plate_camera.json";
  std::optional<std::string> ground_text;
  if (do_gro) {
    if (const auto albedo = gro->Maybe<std::vector<double>>("albedo")) {
      if (albedo->size() != 3) gro->FailAt("albedo", "expected [r, g, b]");
      for (double a : *albedo)
        if (!(a >= 0 && a <= 4)) gro->FailAt("albedo", fmt::format("{:.6g} is not an albedo", a));
      ground_text = nlohmann::json{{"schema", "vbl.ground/1"}, {"height_m", gro->Number("height_m", 0, -1e4, 1e4)},
                                   {"albedo", *albedo}, {"report", {{"source", "the shot file"}}}}.dump(2) + "\n";
    } else {
      ShotStep s = NewStep("ground", "calibrate", "estimate the ground's albedo from the plate and the maps");
      s.args = frame_args({"ground", "--env", F + "/env/env.####.exr", "--plate", plate, "--camera", plate_camera,
                           "--ground", ground_file, "--height-m", fmt::format("{}", gro->Number("height_m", 0, -1e4, 1e4))});
      s.args.erase(std::remove(s.args.begin(), s.args.end(), "--force"), s.args.end());
      const std::string chart_image = F + "/calib/plate/ground.exr";
      if (chart.white > 0 && fs::exists(chart_image)) {
        s.what = "measure the ground's albedo against the ground chart's white squares";
        s.args.insert(s.args.end(), {"--chart", chart_image, "--chart-cols", std::to_string(chart.cols), "--chart-rows",
                                     std::to_string(chart.rows), "--chart-square-m", fmt::format("{}", chart.square_m),
                                     "--chart-white", fmt::format("{}", chart.white)});
      }
      for (const auto& a : ExtraArgs(*gro)) s.args.push_back(a);
      s.inputs = {plate_camera};
      if (chart.white > 0 && fs::exists(chart_image)) s.inputs.push_back(chart_image);
      s.input_sequences = {F + "/env/env.####.exr", plate};
      s.outputs = {ground_file};
      if (!do_pre) RequireSequence(F + "/env/env.####.exr", "the preprocess step is off");
      plan.steps.push_back(s);
    }
  }
  if (do_ren) {
    ShotStep s = NewStep("render", "render", "render the objects lit by the maps and composite them into the plate");
    if (ground_text) s.generated.emplace_back(ground_file, *ground_text);
    const auto scene = ren->Maybe<std::string>("scene");
    const int spp = ren->Integer("spp", 1, 1, 256);
    if (scene) {
      const std::string path = (base / *scene).string();
      if (!fs::exists(path)) ren->FailAt("scene", fmt::format("{}: no such scene file", path));
      s.args = {"--scene", path, "--env", F + "/env/env.####.exr", "--plate", plate, "--out", F + "/render"};
    } else {
      // The default scene: a grey sphere on the shot's ground, seen by its calibrated camera.
      if (!fs::exists(plate_camera) && !(do_cal && plate_captures)) {
        ren->FailAt("scene", fmt::format("required: {} is missing (no calib/plate/ captures to calibrate it from) for the default scene", plate_camera));
      }
      if (!do_gro && !fs::exists(ground_file)) {
        ren->FailAt("scene", fmt::format("required: {} is missing and the ground step is off, for the default scene", ground_file));
      }
      s.args = {"--shot", F};
    }
    s.args.insert(s.args.end(), {"--estimator", ren->Choice("estimator", "mis", {"mis", "brdf", "env", "bis", "smc", "reference"}),
                                 "--spp", std::to_string(spp)});
    s.args = frame_args(s.args);
    s.args.insert(s.args.end(), track_args.begin(), track_args.end());
    for (const auto& a : ExtraArgs(*ren)) s.args.push_back(a);
    if (!do_pre) RequireSequence(F + "/env/env.####.exr", "the preprocess step is off");
    plan.steps.push_back(s);
  }
  // Colour (core/color_space.h): the config and working space for every step, the plate's
  // space for the steps that read the plate.
  if (r.Has("ocio")) {
    ConfigNode oc = r.Object("ocio");
    std::vector<std::string> every, plate_steps;
    if (oc.Has("config")) {
      const std::string c = oc.Required<std::string>("config");
      const std::string path = fs::path(c).is_absolute() ? c : (base / c).lexically_normal().string();
      if (!fs::is_regular_file(path)) oc.FailAt("config", fmt::format("{}: no such OCIO config", path));
      every.insert(every.end(), {"--ocio-config", path});
    }
    if (oc.Has("working_space")) every.insert(every.end(), {"--working-space", oc.Required<std::string>("working_space")});
    if (oc.Has("plate_space")) plate_steps.insert(plate_steps.end(), {"--plate-space", oc.Required<std::string>("plate_space")});
    for (ShotStep& s : plan.steps) {
      s.args.insert(s.args.end(), every.begin(), every.end());
      if (s.name == "color" || s.name == "ground" || s.name == "render") s.args.insert(s.args.end(), plate_steps.begin(), plate_steps.end());
    }
  }
  r.Finish();  // unknown fields, in every section

  // --from / --to, then every stage must be built.
  const auto& names = ShotStepNames();
  auto index = [&](const std::string& name, const char* flag) {
    const auto it = std::find(names.begin(), names.end(), name);
    if (it == names.end()) Fail("{} {}: not a step (steps: {})", flag, name, fmt::join(names, ", "));
    return int(it - names.begin());
  };
  const int from = o.from.empty() ? 0 : index(o.from, "--from");
  const int to = o.to.empty() ? int(names.size()) - 1 : index(o.to, "--to");
  if (from > to) Fail("--from {} comes after --to {}", o.from, o.to);
  std::vector<ShotStep> kept;
  for (ShotStep& s : plan.steps) {
    const int i = index(s.name, "step");
    if (i >= from && i <= to) kept.push_back(std::move(s));
  }
  plan.steps = std::move(kept);
  for (const ShotStep& s : plan.steps)
    if (!StageExecutable(s.stage)) Fail("vbl-{}: not built (needed by the {} step); run scripts/build", s.stage, s.name);
  return plan;
}

}  // namespace vbl
