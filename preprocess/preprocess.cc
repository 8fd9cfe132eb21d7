#include "preprocess/preprocess.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <set>

#include "core/atomic_file.h"
#include "core/bayer.h"
#include "core/calibration_files.h"
#include "core/config.h"
#include "core/content_hash.h"
#include "core/error.h"
#include "core/exr_read.h"
#include "core/exr_write.h"
#include "core/sequence.h"
#include "core/up_to_date.h"
#include "preprocess/latlong_remap.h"

namespace fs = std::filesystem;

namespace vbl::preprocess {
namespace {

// `demosaiced_cfa` (optional): the CFA pattern when the merge filled the colour planes in
// bilinearly (its vbl:demosaic attribute), else empty.
ImageF ReadProbe(const std::string& path, const ProbeCalibration& cal, int frame,
                 SanitizeCounts* sanitized, std::string* demosaiced_cfa = nullptr) {
  ExrReadOptions ro;
  const ExrImage img = ReadExr(path, ro);
  if (img.pixels.channels() < 3) {
    Fail("{}: frame {}: expected an RGB probe image, got channels {}", path, frame,
         fmt::join(img.channels, ","));
  }
  if (img.pixels.width() != cal.width || img.pixels.height() != cal.height) {
    Fail("{}: frame {}: the image is {}x{} but probe.json is for {}x{}", path, frame,
         img.pixels.width(), img.pixels.height(), cal.width, cal.height);
  }
  sanitized->nan += img.nan_count;
  sanitized->inf += img.inf_count;
  if (demosaiced_cfa) {
    demosaiced_cfa->clear();
    // Other values (a local-polynomial merge, none at all) leave the plain edge model.
    for (const AttributeText& a : img.part.attributes) {
      const std::string prefix = "bilinear ";
      if (a.name != "vbl:demosaic" || a.value.rfind(prefix, 0) != 0) continue;
      const std::string cfa = a.value.substr(prefix.size());
      if (!IsBayerPattern(cfa)) {
        Fail("{}: frame {}: vbl:demosaic '{}' names no Bayer pattern (RGGB, BGGR, GRBG, GBRG)", path, frame, a.value);
      }
      *demosaiced_cfa = cfa;
    }
  }
  return img.pixels;
}

// Writes the track, keeping the frames of an earlier run on other frames (a run over --frames
// 1-10 and one over 11-20, or farm tasks side by side, leave one file with all 20) unless it was
// made for another reference centre or radius. An exclusive lock (flock on <track>.lock) keeps
// concurrent tasks from losing each other's frames.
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
      if (old.is_object() && old.value("reference_center_px", nlohmann::json()) == track["reference_center_px"] &&
          old.value("radius_px", nlohmann::json()) == track["radius_px"] && old["frames"].is_array()) {
        std::set<int> fresh;
        for (const auto& f : track["frames"]) fresh.insert(f["frame"].get<int>());
        for (const auto& f : old["frames"])
          if (!fresh.count(f["frame"].get<int>())) track["frames"].push_back(f);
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

nlohmann::json TrackJson(const std::vector<TrackPoint>& track, const ProbeCalibration& cal) {
  nlohmann::json frames = nlohmann::json::array();
  for (const auto& t : track) {
    frames.push_back({{"frame", t.frame},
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
                        {"why", t.fit.why}}}});
  }
  return {{"schema", "vbl.track/1"},
          {"reference_center_px", {cal.ball.cx, cal.ball.cy}},
          {"radius_px", cal.ball.radius},
          {"frames", frames}};
}

}  // namespace

void ValidateOptions(const PreprocessOptions& o) {
  if (o.input.empty()) Fail("--input is required (the probe sequence, e.g. hdr/probe.####.exr)");
  if (o.output.empty()) Fail("--output is required (e.g. env/env.####.exr)");
  if (o.probe_file.empty()) Fail("--probe is required (calib/probe.json)");
  const auto in = SequencePattern::Parse(o.input);
  const auto out = SequencePattern::Parse(o.output);
  if (in.is_sequence() != out.is_sequence()) {
    Fail("--input '{}' and --output '{}' must both be sequences or both single files", o.input, o.output);
  }
  if ((o.width > 0) != (o.height > 0) || (o.width > 0 && o.width != 2 * o.height)) {
    Fail("--size {}x{}: a lat-long map is twice as wide as high", o.width, o.height);
  }
}

RunSummary RunPreprocess(const PreprocessOptions& o) {
  ValidateOptions(o);
  RunSummary summary;
  const ProbeCalibration cal = LoadProbeCalibration(o.probe_file);
  ColorTransform color;
  if (!o.color_file.empty()) color = LoadColorTransform(o.color_file);
  const SequencePattern input = SequencePattern::Parse(o.input);
  const SequencePattern output = SequencePattern::Parse(o.output);
  const FramePlan plan = PlanFrames(input, o.frames.Resolve(input), o.frames.policy());
  summary.missing = long(plan.missing.size());
  const int height = o.height > 0 ? o.height : std::max(8, int(std::lround(2 * cal.ball.radius)));
  const int width = 2 * height;
  const ExrWriteOptions exr = o.out.ExrOptions();

  // 1. The track (stabilisation): every frame, before any output, so repairs can look ahead.
  std::vector<TrackPoint> track;
  for (const FrameSource& f : plan.frames) {
    TrackPoint t;
    t.frame = f.frame;
    t.cx = cal.ball.cx;
    t.cy = cal.ball.cy;
    t.status = "reference";
    track.push_back(t);
  }
  if (o.stabilise) {
    Progress progress("vbl-preprocess: tracking", long(plan.frames.size()));
    MirrorBall guess = cal.ball;
    TrackerOptions tracker = o.tracker;
    for (std::size_t i = 0; i < plan.frames.size(); ++i) {
      SanitizeCounts ignored;
      const ImageF probe = ReadProbe(plan.frames[i].path, cal, plan.frames[i].frame, &ignored, &tracker.demosaiced_cfa);
      BallFit fit = FindBall(probe.view(), guess, tracker);
      if (!fit.found) {
        if (o.strict) {
          Fail("{}: frame {}: ball not found: {}", plan.frames[i].path, plan.frames[i].frame, fit.why);
        }
        spdlog::warn("{}: frame {}: ball not found ({}); holding the track", plan.frames[i].path,
                     plan.frames[i].frame, fit.why);
      } else {
        guess.cx = fit.cx;  // start the next search where the ball was
        guess.cy = fit.cy;
      }
      track[i].fit = fit;
      progress.Advance();
    }
    progress.Finish();
    RepairTrack(track);
  }
  const std::string track_file =
      o.track_file.empty()
          ? (fs::path(output.text()).parent_path() / "track.json").string()
          : o.track_file;
  MergeTrackFile(track_file, TrackJson(track, cal));

  // 2-4. Lat-long, hidden region, colour.
  const LatLongRemap remap(cal, width, height, o.max_taps_per_axis);
  spdlog::info("remap tables {}x{}: {:.2f} taps per texel (at most {}), built in {:.0f} ms", width,
               height, remap.stats().mean_taps, remap.stats().max_taps, remap.stats().build_ms);
  const nlohmann::json calib_hashes = {
      {"probe", HashFile(o.probe_file)},
      {"color", o.color_file.empty() ? std::string("none") : HashFile(o.color_file)}};
  Progress progress("vbl-preprocess", long(plan.frames.size()));
  for (std::size_t i = 0; i < plan.frames.size(); ++i) {
    const FrameSource& f = plan.frames[i];
    const std::string out_path = output.PathFor(f.frame);
    nlohmann::json params = {
        {"size", {width, height}},
        {"filter", {{"kind", "jacobian-box"}, {"max_taps_per_axis", o.max_taps_per_axis}}},
        {"stabilise", o.stabilise},
        {"center_px", {track[i].cx, track[i].cy}},
        {"hidden", {{"enabled", o.blur_hidden}, {"cone_deg", o.hidden.cone_deg},
                    {"blend_deg", o.hidden.blend_deg}, {"max_level", o.hidden.max_level},
                    {"camera_mask_deg", o.hidden.camera_mask_deg}}},
        {"color", !o.color_file.empty()},
        {"pixel_type", o.out.pixel_type},
        {"compression", CompressionName(exr.compression)}};
    if (f.held) params["held_from"] = f.source_frame;
    const nlohmann::json inputs = {{"frame", HashFile(f.path)}, {"calibration", calib_hashes}};
    if (!NeedsWrite(out_path, params, inputs, o.out.force)) {
      ++summary.skipped;
      progress.Advance();
      continue;
    }
    const ImageF probe = ReadProbe(f.path, cal, f.frame, &summary.sanitized);
    ImageF env(width, height, 3);
    remap.Apply(probe.view(), track[i].cx, track[i].cy, env.view());
    if (o.blur_hidden) BlurHiddenRegion(env.view(), cal, o.hidden);
    if (!color.identity()) {
      for (std::size_t p = 0; p < env.pixel_count(); ++p) color.Apply(env.data() + 3 * p);
    }
    Metadata meta;
    meta.stage = "preprocess";
    meta.envmap = "latlong";
    meta.params = params;
    meta.inputs = inputs;
    meta.extra["vbl:color_transform"] = o.color_file.empty() ? "none" : o.color_file;
    const ExrWriteReport report = WriteExr(out_path, env.view(), meta, exr);
    summary.sanitized += report.sanitized;
    ++summary.written;
    progress.Advance();
  }
  progress.Finish();
  return summary;
}

}  // namespace vbl::preprocess
