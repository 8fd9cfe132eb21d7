#include "preprocess/track_file.h"

#include <fcntl.h>
#include <spdlog/spdlog.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <set>

#include "core/atomic_file.h"
#include "core/config.h"
#include "core/error.h"

namespace fs = std::filesystem;

namespace vbl::preprocess {

nlohmann::json TrackerKey(const TrackerOptions& o, const std::string& probe_hash) {
  return {{"revision", kTrackerRevision},
          {"probe", probe_hash},
          {"rays", o.rays},
          {"search_px", o.search_px},
          {"min_step", o.min_step},
          {"min_fraction", o.min_fraction},
          {"flat_inside", o.flat_inside},
          {"departure", o.departure},
          {"prior_px", o.prior_px},
          {"edge_model", o.edge_model},
          {"edge_model_min_radius_px", o.edge_model_min_radius_px},
          {"demosaiced_cfa", o.demosaiced_cfa}};
}

namespace {

bool SameReference(const nlohmann::json& a, const nlohmann::json& b) {
  return a.is_object() && a.value("reference_center_px", nlohmann::json()) == b["reference_center_px"] &&
         a.value("radius_px", nlohmann::json()) == b["radius_px"] && a.contains("frames") && a["frames"].is_array();
}

}  // namespace

std::map<int, CachedFit> LoadCachedFits(const std::string& path, const nlohmann::json& key,
                                        const ProbeCalibration& cal) {
  std::map<int, CachedFit> fits;
  if (!fs::exists(path)) return fits;
  nlohmann::json old;
  try {
    old = ParseJsonFile(path);
  } catch (const Error& e) {
    spdlog::warn("{}: unreadable ({}); every frame is tracked again", path, e.what());
    return fits;
  }
  const nlohmann::json reference = {{"reference_center_px", {cal.ball.cx, cal.ball.cy}}, {"radius_px", cal.ball.radius}};
  if (!SameReference(old, reference) || old.value("tracker", nlohmann::json()) != key) return fits;
  try {
    for (const auto& f : old["frames"]) {
      if (!f.contains("input") || !f.contains("fit") || f.value("status", "") == "reference") continue;
      const nlohmann::json& j = f["fit"];
      CachedFit c;
      c.input = f["input"].get<std::string>();
      c.fit.found = j.at("found").get<bool>();
      c.fit.cx = j.at("center_px").at(0).get<double>();
      c.fit.cy = j.at("center_px").at(1).get<double>();
      c.fit.radius = j.at("radius_px").get<double>();
      c.fit.edge_points = j.at("edge_points").get<int>();
      c.fit.rms_px = j.at("rms_px").get<double>();
      c.fit.edge_model = j.at("method").get<std::string>() == "edge model";
      c.fit.rim_ratio = j.at("rim_ratio").get<double>();
      c.fit.why = j.at("why").get<std::string>();
      fits[f.at("frame").get<int>()] = c;
    }
  } catch (const nlohmann::json::exception& e) {
    spdlog::warn("{}: a frame's fit is malformed ({}); every frame is tracked again", path, e.what());
    fits.clear();
  }
  return fits;
}

nlohmann::json TrackJson(const std::vector<TrackPoint>& track, const std::vector<std::string>& inputs,
                         const nlohmann::json& key, const ProbeCalibration& cal) {
  nlohmann::json frames = nlohmann::json::array();
  for (std::size_t i = 0; i < track.size(); ++i) {
    const TrackPoint& t = track[i];
    nlohmann::json f = {{"frame", t.frame},
                        {"status", t.status},
                        {"center_px", {t.cx, t.cy}},
                        {"fit",
                         {{"found", t.fit.found},
                          {"center_px", {t.fit.cx, t.fit.cy}},
                          {"radius_px", t.fit.radius},
                          {"edge_points", t.fit.edge_points},
                          {"rms_px", t.fit.rms_px},
                          {"method", t.fit.edge_model ? "edge model" : "rays"},
                          {"rim_ratio", t.fit.rim_ratio},
                          {"why", t.fit.why}}}};
    if (i < inputs.size() && !inputs[i].empty()) f["input"] = inputs[i];
    frames.push_back(f);
  }
  return {{"schema", "vbl.track/1"},
          {"reference_center_px", {cal.ball.cx, cal.ball.cy}},
          {"radius_px", cal.ball.radius},
          {"tracker", key},
          {"frames", frames}};
}

void MergeTrackFile(const std::string& path, nlohmann::json track) {
  const std::string lock_path = path + ".lock";
  if (fs::path(path).has_parent_path()) fs::create_directories(fs::path(path).parent_path());
  const int fd = ::open(lock_path.c_str(), O_CREAT | O_RDWR | O_CLOEXEC, 0644);
  if (fd < 0) Fail("{}: cannot create the lock file", lock_path);
  while (::flock(fd, LOCK_EX) != 0 && errno == EINTR) {
  }
  try {
    if (fs::exists(path)) {
      nlohmann::json old;
      try {
        old = ParseJsonFile(path);
      } catch (const Error& e) {
        spdlog::warn("{}: unreadable ({}); replaced", path, e.what());
      }
      if (SameReference(old, track)) {
        std::set<int> fresh;
        for (const auto& f : track["frames"]) fresh.insert(f["frame"].get<int>());
        // Frames tracked otherwise stay, but without their input hashes: never reused.
        const bool same_tracker = old.value("tracker", nlohmann::json()) == track["tracker"];
        int malformed = 0;
        for (nlohmann::json f : old["frames"]) {
          if (!f.is_object() || !f.contains("frame") || !f["frame"].is_number_integer()) {
            ++malformed;  // a hand edit or another tool's: dropped, its frame tracked when next asked
            continue;
          }
          if (fresh.count(f["frame"].get<int>())) continue;
          if (!same_tracker) f.erase("input");
          track["frames"].push_back(f);
        }
        if (malformed > 0) spdlog::warn("{}: {} malformed frame entries dropped", path, malformed);
        std::sort(track["frames"].begin(), track["frames"].end(),
                  [](const nlohmann::json& a, const nlohmann::json& b) { return a["frame"].get<int>() < b["frame"].get<int>(); });
      }
    }
    WriteTextAtomically(path, track.dump(2) + "\n");
  } catch (...) {
    ::close(fd);
    throw;
  }
  ::close(fd);  // releases the lock
}

}  // namespace vbl::preprocess
