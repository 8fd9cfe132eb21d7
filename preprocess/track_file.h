// The ball track on disk (track.json, schema vbl.track/1): per frame the centre used and the
// tracker's fit, with the content hash of the frame it came from, under a key of what else the
// fit depends on (the probe calibration's hash, the tracker's options and revision). A rerun
// reuses the fits of frames whose hash and key match instead of reading and tracking them again,
// so an interrupted or repeated run costs only the frames it has not seen.
#pragma once

#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/ball_finder.h"
#include "core/calibration_files.h"

namespace vbl::preprocess {

// What a fit depends on besides its frame. Bump kTrackerRevision when the tracker's answers
// change for the same options.
inline constexpr int kTrackerRevision = 1;
nlohmann::json TrackerKey(const TrackerOptions& options, const std::string& probe_hash);

struct CachedFit {
  std::string input;  // the frame's content hash
  BallFit fit;
};

// The fits of `path` made under `key` for the same reference centre and radius; empty when the
// file is absent, unreadable (a warning) or made otherwise.
std::map<int, CachedFit> LoadCachedFits(const std::string& path, const nlohmann::json& key,
                                        const ProbeCalibration& cal);

// inputs[i]: the content hash of track[i]'s frame (empty: not recorded).
nlohmann::json TrackJson(const std::vector<TrackPoint>& track, const std::vector<std::string>& inputs,
                         const nlohmann::json& key, const ProbeCalibration& cal);

// Writes the track, keeping the frames of an earlier run on other frames (a run over --frames
// 1-10 and one over 11-20, or farm tasks side by side, leave one file with all 20) unless it was
// made for another reference centre or radius. An exclusive lock (flock on <track>.lock) keeps
// concurrent tasks from losing each other's frames.
void MergeTrackFile(const std::string& path, nlohmann::json track);

}  // namespace vbl::preprocess
