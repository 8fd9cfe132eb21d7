#include "preprocess/preprocess.h"

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <spdlog/spdlog.h>

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <map>
#include <optional>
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
#include "preprocess/track_file.h"

namespace fs = std::filesystem;

namespace vbl::preprocess {
namespace {

// `demosaiced_cfa` (optional): the CFA pattern when the merge filled the colour planes in
// bilinearly (its vbl:demosaic attribute), else empty.
ImageF ReadProbe(const std::string& path, const ProbeCalibration& cal, int frame,
                 SanitizeCounts* sanitized, std::string* demosaiced_cfa = nullptr) {
  ExrReadOptions ro;
  ro.check_header = [&](const ExrPartInfo& p) {  // before a pixel is decoded
    if (!p.HasChannel("R") || !p.HasChannel("G") || !p.HasChannel("B")) {
      std::vector<std::string> names;
      for (const ExrChannelInfo& c : p.channels) names.push_back(c.name);
      Fail("{}: frame {}: expected an RGB probe image, got channels {}", path, frame, fmt::join(names, ","));
    }
    if (p.width() != cal.width || p.height() != cal.height) {
      Fail("{}: frame {}: the image is {}x{} but probe.json is for {}x{}", path, frame, p.width(), p.height(), cal.width,
           cal.height);
    }
  };
  ExrImage img = ReadExr(path, ro);
  const SanitizeCounts bad{img.nan_count, img.inf_count};
  CheckInputFrame(path, frame, bad, std::int64_t(img.pixels.pixels().size()));
  *sanitized += bad;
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

// A lat-long map of at most kMaxImagePixels (16384 x 8192): its tables and frames are allocated
// from this size, so 60000x30000 is refused here instead of taking the machine's memory.
void CheckMapSize(std::int64_t width, std::int64_t height, const char* what) {
  if (width * height > kMaxImagePixels) {
    Fail("{} {}x{}: at most {} pixels ({}x{})", what, width, height, kMaxImagePixels, 16384, 8192);
  }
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
  CheckMapSize(o.width, o.height, "--size");
  if (!o.camera_track.path.empty() && o.plate_camera.empty()) {
    Fail("--camera-track needs --plate-camera (calib/plate_camera.json: the pose the rig's rotation was calibrated at)");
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
  CheckMapSize(width, height, "the map size from the ball's diameter (give --size)");
  const ExrWriteOptions exr = o.out.ExrOptions();
  // The probe's rotation at each frame: fixed, or following the plate camera's track.
  const std::optional<CameraTrack> camera_track = o.camera_track.Load();
  Mat3 probe_to_plate;
  if (camera_track) {
    const CameraCalibration plate_camera = LoadCameraCalibration(o.plate_camera);
    probe_to_plate = Transpose(plate_camera.camera_to_world) * cal.probe_to_world;
    for (const FrameSource& f : plan.frames) camera_track->At(f.frame);  // every frame there, before any work
  }
  auto probe_to_world = [&](int frame) {
    return camera_track ? camera_track->At(frame).camera_to_world * probe_to_plate : cal.probe_to_world;
  };

  // 1. The track (stabilisation): every frame, before any output, so repairs can look ahead.
  // Fits of frames tracked before (same content, calibration and tracker) come from the track
  // file instead of being read and tracked again.
  const std::string track_file =
      o.track_file.empty()
          ? (fs::path(output.text()).parent_path() / "track.json").string()
          : o.track_file;
  const nlohmann::json tracker_key = TrackerKey(o.tracker, HashFile(o.probe_file));
  std::vector<TrackPoint> track;
  std::vector<std::string> frame_hashes;
  // Frames decoded for tracking, kept for resampling (within probe_cache_mb).
  struct DecodedProbe {
    ImageF image;
    SanitizeCounts sanitized;
  };
  std::map<std::size_t, DecodedProbe> decoded;
  for (const FrameSource& f : plan.frames) {
    TrackPoint t;
    t.frame = f.frame;
    t.cx = cal.ball.cx;
    t.cy = cal.ball.cy;
    t.status = "reference";
    track.push_back(t);
    frame_hashes.push_back(HashFile(f.path));
  }
  if (o.stabilise) {
    const std::map<int, CachedFit> cached = o.out.force ? std::map<int, CachedFit>() : LoadCachedFits(track_file, tracker_key, cal);
    Progress progress("vbl-preprocess: tracking", long(plan.frames.size()));
    MirrorBall guess = cal.ball;
    TrackerOptions tracker = o.tracker;
    int reused = 0;
    std::size_t cached_bytes = 0;
    for (std::size_t i = 0; i < plan.frames.size(); ++i) {
      const auto it = cached.find(plan.frames[i].frame);
      BallFit fit;
      if (it != cached.end() && it->second.input == frame_hashes[i]) {
        fit = it->second.fit;
        ++reused;
      } else {
        SanitizeCounts counts;
        ImageF probe = ReadProbe(plan.frames[i].path, cal, plan.frames[i].frame, &counts, &tracker.demosaiced_cfa);
        fit = FindBall(probe.view(), guess, tracker);
        const std::size_t bytes = probe.pixels().size() * sizeof(float);
        if (cached_bytes + bytes <= std::size_t(std::max(0, o.probe_cache_mb)) << 20) {
          cached_bytes += bytes;
          decoded.emplace(i, DecodedProbe{std::move(probe), counts});
        }
      }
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
    if (reused > 0) spdlog::info("{}: {} of {} fits reused (frames unchanged)", track_file, reused, plan.frames.size());
    RepairTrack(track);
  }
  // Only tracked frames carry their input hash: a run without stabilisation leaves nothing to reuse.
  MergeTrackFile(track_file, TrackJson(track, o.stabilise ? frame_hashes : std::vector<std::string>(), tracker_key, cal));

  // 2-4. Lat-long, hidden region, colour.
  // The remap tables, built when the first frame needs writing (a rerun with every frame up to
  // date builds nothing).
  // A moving rig's tables are rebuilt when the rotation changes (every frame of a pan).
  std::optional<LatLongRemap> remap;
  ProbeCalibration remap_cal;
  int builds = 0;
  double build_ms = 0;
  auto tables = [&](const ProbeCalibration& frame_cal) -> const LatLongRemap& {
    if (!remap || RowMajor(remap_cal.probe_to_world) != RowMajor(frame_cal.probe_to_world)) {
      remap.emplace(frame_cal, width, height, o.max_taps_per_axis);
      remap_cal = frame_cal;
      build_ms += remap->stats().build_ms;
      if (builds++ == 0) {
        spdlog::info("remap tables {}x{}: {:.2f} taps per texel (at most {}), built in {:.0f} ms", width, height,
                     remap->stats().mean_taps, remap->stats().max_taps, remap->stats().build_ms);
      }
    }
    return *remap;
  };
  const nlohmann::json calib_hashes = {
      {"probe", HashFile(o.probe_file)},
      {"color", o.color_file.empty() ? std::string("none") : HashFile(o.color_file)},
      {"camera_track", o.camera_track.Key()},
      {"plate_camera", camera_track ? HashFile(o.plate_camera) : std::string("none")}};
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
    ProbeCalibration frame_cal = cal;
    frame_cal.probe_to_world = probe_to_world(f.frame);
    if (camera_track) params["probe_to_world"] = RowMajor(frame_cal.probe_to_world);
    if (f.held) params["held_from"] = f.source_frame;
    const nlohmann::json inputs = {{"frame", frame_hashes[i]}, {"calibration", calib_hashes}};
    if (!NeedsWrite(out_path, params, inputs, o.out.force)) {
      ++summary.skipped;
      progress.Advance();
      continue;
    }
    ImageF probe;
    if (auto kept = decoded.find(i); kept != decoded.end()) {
      probe = std::move(kept->second.image);
      summary.input_sanitized += kept->second.sanitized;
      decoded.erase(kept);
    } else {
      probe = ReadProbe(f.path, cal, f.frame, &summary.input_sanitized);
    }
    ImageF env(width, height, 3);
    tables(frame_cal).Apply(probe.view(), track[i].cx, track[i].cy, env.view());
    if (o.blur_hidden) BlurHiddenRegion(env.view(), frame_cal, o.hidden);
    if (!color.identity()) {
      for (std::size_t p = 0; p < env.pixel_count(); ++p) color.Apply(env.data() + 3 * p);
    }
    Metadata meta;
    meta.stage = "preprocess";
    meta.envmap = "latlong";
    meta.params = params;
    meta.inputs = inputs;
    meta.extra["vbl:color_transform"] = o.color_file.empty() ? "none" : o.color_file;
    // Without the colour fit the map is still the probe camera's own RGB.
    if (o.color_file.empty()) meta.color_space = "vbl - camera native";
    meta.extra["vbl:probe_to_world"] = fmt::format("{:.9g}", fmt::join(RowMajor(frame_cal.probe_to_world), " "));
    const ExrWriteReport report = WriteExr(out_path, env.view(), meta, exr);
    summary.output_sanitized += report.sanitized;
    ++summary.written;
    progress.Advance();
  }
  progress.Finish();
  if (builds > 1) spdlog::info("remap tables built {} times (the rig turned), {:.0f} ms each", builds, build_ms / builds);
  return summary;
}

}  // namespace vbl::preprocess
