#include "bench/common/cycles_script.h"

#include <fmt/format.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>

namespace vbl::bench {

std::string CyclesWorldAndRenders(const std::string& map_path, int threads, int width, int height, const std::vector<int>& spp,
                                  const std::string& out_prefix, bool transparent_film) {
  std::string spp_list;
  for (int v : spp) spp_list += fmt::format("{},", v);
  return fmt::format(R"PY(world = bpy.data.worlds.new("env"); scene.world = world; world.use_nodes = True
env = world.node_tree.nodes.new("ShaderNodeTexEnvironment")
env.image = bpy.data.images.load("{map}"); env.image.colorspace_settings.name = "Linear"
env.interpolation = "Closest"
world.node_tree.links.new(env.outputs["Color"], world.node_tree.nodes["Background"].inputs["Color"])
scene.render.engine = "CYCLES"; scene.cycles.device = "CPU"
scene.cycles.max_bounces = 0; scene.cycles.use_denoising = False; scene.cycles.use_adaptive_sampling = False
scene.cycles.filter_width = 0.01; scene.cycles.seed = 1
scene.render.threads_mode = "FIXED"; scene.render.threads = {threads}
scene.render.resolution_x = {w}; scene.render.resolution_y = {h}; scene.render.resolution_percentage = 100
scene.view_settings.view_transform = "Standard"; scene.view_settings.look = "None"
scene.render.image_settings.file_format = "OPEN_EXR"; scene.render.image_settings.color_depth = "32"
scene.render.image_settings.color_mode = "{mode}"
scene.render.film_transparent = {transparent}
for spp in [{spp}]:
    scene.cycles.samples = spp
    scene.render.filepath = "{out}%d.exr" % spp
    t0 = time.time(); bpy.ops.render.render(write_still=True); t1 = time.time()
    print("VBLTIME %d %.4f" % (spp, t1 - t0), flush=True)
)PY",
                     fmt::arg("map", map_path), fmt::arg("threads", threads), fmt::arg("w", width), fmt::arg("h", height),
                     fmt::arg("mode", transparent_film ? "RGBA" : "RGB"), fmt::arg("transparent", transparent_film ? "True" : "False"),
                     fmt::arg("spp", spp_list), fmt::arg("out", out_prefix));
}

std::map<int, double> RunCyclesScript(const std::string& scratch, const std::string& name, const std::string& script,
                                      const std::vector<int>& spp) {
  std::ofstream(scratch + "/" + name + ".py") << script;
  const std::string log = scratch + "/" + name + ".log";
  const int rc = std::system(fmt::format("blender -b --factory-startup -noaudio -P {}/{}.py > {} 2>&1", scratch, name, log).c_str());
  std::map<int, double> seconds;
  std::ifstream in(log);
  for (std::string line; std::getline(in, line);) {
    int s = 0;
    double t = 0;
    if (std::sscanf(line.c_str(), "VBLTIME %d %lf", &s, &t) == 2) seconds[s] = t;
  }
  if (rc != 0 || seconds.size() != spp.size()) {
    fmt::print("cycles: blender failed (exit {}), see {}\n", rc, log);
    seconds.clear();
  }
  return seconds;
}

}  // namespace vbl::bench
