#include "capture/merge.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <filesystem>

#include "capture/hdr_merge.h"
#include "core/calibration_files.h"
#include "core/content_hash.h"
#include "core/error.h"
#include "core/raw_format.h"
#include "core/exr_read.h"
#include "core/exr_write.h"
#include "core/sequence.h"
#include "core/up_to_date.h"

namespace vbl::capture {
namespace {

std::string ForSensor(const std::string& pattern, const std::string& id) {
  const auto at = pattern.find("{sensor}");
  if (at == std::string::npos) Fail("--raw '{}': the pattern needs {{sensor}} where the sensor id goes", pattern);
  std::string s = pattern;
  s.replace(at, 8, id);
  return s;
}

}  // namespace

RunSummary RunMerge(const MergeOptions& o) {
  RunSummary summary;
  const RigCalibration rig = LoadRigCalibration(o.rig);
  for (const SensorCalibration& s : rig.sensors) {
    if (!s.calibrated) Fail("{}: sensor {} is not calibrated (no gain_dn_per_e): run vbl-calibrate sensors first", o.rig, s.id);
  }
  std::vector<SequencePattern> inputs;
  for (const auto& s : rig.sensors) inputs.push_back(SequencePattern::Parse(ForSensor(o.raw, s.id)));
  const SequencePattern output = SequencePattern::Parse(o.output);
  const std::vector<int> frames = o.frames.Resolve(inputs[0]);
  const HdrMerger merger(rig, MergeSettings{ParseMergeMethod(o.method)});
  if (o.method == "ml") spdlog::info("merge (ml): {} pixels per vector step on this CPU", merger.lanes());
  // revision: the merge's output changed (2: one interpolation per colour plane, the margin
  // under saturation), so frames merged before are merged again.
  const nlohmann::json params = {{"method", o.method == "ml" ? std::string("ml-order0") : o.method},
                                 {"revision", 3}, {"rig", HashFile(o.rig)}};
  ImageF hdr;
  MergeStats total;
  const ExrWriteOptions exr = o.out.ExrOptions();
  Progress progress("vbl-capture merge", std::int64_t(frames.size()));
  for (int f : frames) {
    std::vector<std::string> paths;
    std::vector<std::string> missing;
    for (std::size_t k = 0; k < inputs.size(); ++k) {
      paths.push_back(inputs[k].PathFor(f));
      if (!std::filesystem::exists(paths.back())) missing.push_back(rig.sensors[k].id);
    }
    if (!missing.empty()) {
      spdlog::warn("frame {}: incomplete group (no frame from {}); not merged", f, fmt::join(missing, ", "));
      ++summary.missing;
      progress.Advance();
      continue;
    }
    nlohmann::json in = nlohmann::json::object();
    for (const auto& p : paths) in[p] = HashFile(p);
    const std::string out_path = output.PathFor(f);
    if (!NeedsWrite(out_path, params, in, o.out.force)) {
      ++summary.skipped;
      progress.Advance();
      continue;
    }
    std::vector<ImageU32> raws;
    int width = 0, height = 0;  // the first sensor's; every other must match (checked before decoding)
    for (std::size_t k = 0; k < paths.size(); ++k) {
      ExrReadOptions ro;
      ro.check_header = [&](const ExrPartInfo& p) {
        if (p.channels.size() != 1 || p.channels[0].type != Imf::UINT) {
          Fail("{}: frame {}: sensor {}: expected one UINT channel of raw data", paths[k], f, rig.sensors[k].id);
        }
        CheckRawFormat(RawFormatOf(p, paths[k]), rig, paths[k], f, o.rig);
        if (k == 0) width = p.width(), height = p.height();
        if (p.width() != width || p.height() != height) {
          Fail("{}: frame {}: sensor {}: {}x{}, but sensor {} is {}x{}", paths[k], f, rig.sensors[k].id, p.width(),
               p.height(), rig.sensors[0].id, width, height);
        }
      };
      ExrImage img = ReadExr(paths[k], ro);
      if (!img.is_uint || img.uint_pixels.channels() != 1) {
        Fail("{}: frame {}: sensor {}: expected one UINT channel of raw data", paths[k], f, rig.sensors[k].id);
      }
      // A frame of another bit depth would read as clipped everywhere: say so instead.
      const std::uint32_t top = (std::uint32_t(1) << rig.bits) - 1;
      const std::uint32_t largest = *std::max_element(img.uint_pixels.pixels().begin(), img.uint_pixels.pixels().end());
      if (largest > top) {
        Fail("{}: frame {}: sensor {}: raw value {} is beyond the rig's {}-bit range (bits in {})", paths[k], f,
             rig.sensors[k].id, largest, rig.bits, o.rig);
      }
      raws.push_back(std::move(img.uint_pixels));
    }
    std::vector<const ImageU32*> ptrs;
    for (const auto& r : raws) ptrs.push_back(&r);
    MergeStats stats;
    merger.Merge(ptrs, &hdr, &stats);
    total.sensor_tiles += stats.sensor_tiles;
    total.skipped_clipped += stats.skipped_clipped;
    total.skipped_below_floor += stats.skipped_below_floor;
    if (stats.clipped_everywhere > 0) {
      spdlog::debug("frame {}: {} pixel-channels clipped in every sensor (written as the largest estimate)", f,
                    stats.clipped_everywhere);
    }
    Metadata m;
    m.stage = "capture";
    m.params = params;
    m.inputs = in;
    m.color_space = "vbl - camera native";
    m.timecode_frame = f;
    m.extra["vbl:colorspace"] = "camera native (the colour filters' primaries), reference-sensor electrons";
    m.extra["vbl:clipped_everywhere"] = std::to_string(stats.clipped_everywhere);
    // How the colour planes were filled in: preprocess's ball tracker models a bilinear
    // demosaic's blur of the edge (core/ball_edge_fit.h).
    m.extra["vbl:demosaic"] = o.method == "ml" ? "bilinear " + rig.cfa : "local polynomial (" + o.method + ")";
    summary.output_sanitized += WriteExr(out_path, hdr.view(), m, exr).sanitized;
    ++summary.written;
    progress.Advance();
  }
  progress.Finish();
  if (total.sensor_tiles > 0) {
    spdlog::info("merge ({}): {:.1f}% of sensor tiles skipped ({} wholly clipped, {} wholly below the noise floor)",
                 o.method, 100.0 * double(total.skipped_sensor_tiles()) / double(total.sensor_tiles), total.skipped_clipped,
                 total.skipped_below_floor);
  }
  return summary;
}

}  // namespace vbl::capture
