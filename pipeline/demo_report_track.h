// Pieces of the demo report (pipeline/demo_report.h) shared by its still and moving parts: a row of
// the accuracy table, the render arguments with the true calibration, and the rows of a moving
// take (the matchmove's track, the maps' rotation, the object held fixed in the world).
#pragma once

#include <nlohmann/json.hpp>

#include <filesystem>
#include <string>
#include <vector>

namespace vbl {

struct ReportRow {
  std::string stage, quantity;
  double value;
  std::string unit;
  double target;  // NaN: no target
};

// The vbl-render arguments that draw the run's scene (the shot file's render.scene, or the
// default sphere) through the true calibration — written as a shot's calib/ under `true_shot`
// (the plate camera, and the ground from the answers) — and, for a moving take, along the true
// track (truth/track/plate.chan).
std::vector<std::string> TrueSceneArgs(const std::filesystem::path& out, const std::filesystem::path& shot,
                                       const std::filesystem::path& true_shot);

// For a take with truth/track/: the delivered track against the truth (the input's noise, no
// target); each map's rotation (vbl:probe_to_world) against the true probe pose at its frame;
// the object's projected centroid (the beauty's alpha) against a render through the true
// calibration and track, RMS over frames (target 0.5 px) and worst frame (the track's jitter, no
// target). `sp`: the probe's target scale.
void AddTrackRows(const std::filesystem::path& out, const std::filesystem::path& shot, const nlohmann::json& answers,
                  double sp, std::vector<ReportRow>* rows);

}  // namespace vbl
