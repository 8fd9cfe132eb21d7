// The part of bench_render's Blender scripts that every Cycles peer row shares: the map as the
// world (linear, nearest texel, as vbl reads it), Cycles on the CPU with direct light only (no
// bounces, no denoising, no adaptive sampling, a box filter), `threads` threads, EXR output, and
// one render per sample count, each timed ("VBLTIME spp seconds" on stdout).
#pragma once

#include <map>
#include <string>
#include <vector>

namespace vbl::bench {

std::string CyclesWorldAndRenders(const std::string& map_path, int threads, int width, int height, const std::vector<int>& spp,
                                  const std::string& out_prefix, bool transparent_film);

// Writes `script` to <scratch>/<name>.py, runs it in headless Blender (its output in
// <scratch>/<name>.log) and returns each render's seconds by sample count; empty when Blender
// failed or did not time every one of `spp` (the log says why).
std::map<int, double> RunCyclesScript(const std::string& scratch, const std::string& name, const std::string& script,
                                      const std::vector<int>& spp);

}  // namespace vbl::bench
