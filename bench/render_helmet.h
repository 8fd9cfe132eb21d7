// bench_render's production-asset rows: the DamagedHelmet glTF (textured, as authored) under
// pedestrian_overpass_1k.hdr, MIS, beside the untextured sphere in the same run (rays per second),
// Blender Cycles rendering the same glTF (direct light and emission only) at equal error, and the
// texture lookups themselves against OpenImageIO's TextureSystem. Rows carry "scene": "helmet".
#pragma once

#include <string>

#include "bench/common/bench_report.h"

namespace vbl::bench {

struct HelmetBenchOptions {
  std::string data;  // ../shared/data (the helmet and the map); rows are skipped without it
  int width = 640, height = 360;
  int threads = 2, repeats = 1, reference_samples = 256;
  bool cycles = true;  // where Blender is installed
  bool quick = false;
  std::string scratch;
};

void HelmetRows(Report& report, const HelmetBenchOptions& options);

}  // namespace vbl::bench
