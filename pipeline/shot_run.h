// `vbl run shot.json`: a whole take end to end — the stages as separate processes in pipeline
// order, connected by the files on disk. A shot file (schema vbl.shot/1):
//   {"schema": "vbl.shot/1",
//    "folder": "shot",            the take's folder (relative to the shot file), laid out as a
//                                 vbl-fixture shot: raw/<sensor>.####.exr, calib/{dark,flat,
//                                 checkerboard,ball,plate,lights}/, plate/plate.####.exr
//    "frames": "1-60",            optional; default every frame on disk
//    "track": {"file": "track/plate.chan", "rotation_order": "ZXY"},  a moving rig: the plate
//                                 camera's track (relative to the folder; "fps", "start_frame",
//                                 "camera" for glTF / FBX), given to preprocess, color and render
//    "ocio": {"config": "studio.ocio", "working_space": "ACEScg",   optional (core/color_space.h):
//             "plate_space": "ARRI LogC3 (EI800) - AWG"},   given to every step; the plate's
//                                 space to color, ground and render
//    "calibrate": {"ball_reflectance": 0.7,      required: the ball's spec sheet
//                  "probe_camera": "orthographic" (or "perspective" with "distance_radii"),
//                  "ground_chart": {"cols": 9, "rows": 6, "square_m": 0.25},  with calib/plate/
//                  "view_board": {"cols": 9, "rows": 6},  the hand-held board's corners
//                  "probe_to_plate": [9 numbers],  the rig's rotation when known mechanically
//                                                  (else fitted from calib/lights/)
//                  "yaw_deg": 90, "pitch_deg": 0,  the probe's pose where the shot has no
//                                                  plate camera captures
//                  "args": [...]},
//    "capture":   {"replay": false, "args": [...]},
//    "preprocess": {"args": [...]},
//    "color":     {"camera": "calib/plate_camera.json", "loss": "cauchy", "args": [...]},
//    "ground":    {"albedo": [r, g, b], "height_m": 0} (the user's; else estimated, "args": [...]),
//    "render":    {"scene": "scene.json" (else a grey sphere on the shot's ground),
//                  "estimator": "mis", "spp": 1, "args": [...]}}
// A stage set to false is left out (its outputs must then be on disk already); "args" are
// passed to the stage as they are. Steps, in order (names for --from/--to):
//   calibrate         sensors, registration, ball, plate camera, rig rotation
//                                                              -> calib/{rig,probe,plate_camera}.json
//   capture           merge the raw sensors to HDR             -> hdr/probe.####.exr
//   preprocess        mirror ball -> lat-long, no colour       -> env_nocolor/env.####.exr
//   color             Ceres fit of probe -> plate colour       -> calib/color.json
//   preprocess-color  lat-long with the colour applied         -> env/env.####.exr
//   ground            the ground's albedo from the plate         -> calib/ground.json
//   render            objects lit by env/, composited          -> render/comp.####.exr
// Without "color" the single preprocess step writes env/ directly. Frame stages skip frames that
// are up to date themselves; the calibration steps are skipped here when a record of their
// inputs (content hashes), arguments and outputs under <folder>/.vbl-run/ still matches — so a
// rerun after a kill -9 redoes only what was not finished. Everything is checked (schema,
// unknown fields, inputs on disk, stages built) before the first step runs.
#pragma once

#include <string>
#include <utility>
#include <vector>

namespace vbl {

struct ShotStep {
  std::string name;   // calibrate, capture, ...
  std::string stage;  // the executable: vbl-<stage>
  std::string what;   // one line for the log
  std::vector<std::string> args;
  // For steps without per-frame skipping: the files whose content decides whether to rerun,
  // and the files the step writes. Empty `outputs`: the stage skips up-to-date frames itself.
  std::vector<std::string> inputs, outputs;
  // Sequences (patterns) whose frames on disk are inputs too, expanded when the step is checked:
  // they may be written by an earlier step of the same run (the colour fit reads preprocess's
  // maps).
  std::vector<std::string> input_sequences;
  // Files the step reads that the run itself generates (path, content): written, when they
  // differ, just before the step is checked and run, so planning (and --dry-run) writes nothing.
  std::vector<std::pair<std::string, std::string>> generated;
};

struct ShotPlan {
  std::string folder;  // absolute
  std::string frames;  // the frames to run ("" : every frame on disk)
  std::vector<ShotStep> steps;
};

struct ShotRunOptions {
  std::string shot_file;
  std::string from, to;  // step names; empty: the first, the last
  std::string frames;    // overrides the shot file's
  bool force = false;    // redo everything
  bool dry_run = false;  // print the commands only
};

// Reads and checks the shot file; throws Error naming the file and field, or the missing input.
ShotPlan PlanShot(const ShotRunOptions& options);

// The step names in order (for --from / --to and help).
const std::vector<std::string>& ShotStepNames();

// Runs the plan; returns 0, or the exit code of the first failing stage.
int RunShot(const ShotPlan& plan, const ShotRunOptions& options);

// The farm: `vbl run --slurm`. The calibration steps (calibrate, color: they need every frame)
// run as single jobs; each run of frame steps between them is a job array of `chunk` frames per
// task (sbatch --array --wait), each task a `vbl run --from A --to B --frames CHUNK` on the same
// shot file. SMC reinitialises its particles at each task's first frame (as after any gap), so
// chunks are independent; the ball track is merged across tasks (preprocess locks track.json).
// A failed task is resubmitted up to `retries` times; every task's state is reported, with its
// log under <folder>/.vbl-run/slurm/.
struct SlurmOptions {
  bool enabled = false;
  int chunk = 10;
  int retries = 1;
  std::string partition;
  std::vector<std::string> sbatch_args;  // passed to every sbatch
};

int RunShotOnSlurm(const ShotPlan& plan, const ShotRunOptions& options, const SlurmOptions& slurm);

// `vbl run ...`
int RunShotCommand(int argc, char** argv);

}  // namespace vbl
