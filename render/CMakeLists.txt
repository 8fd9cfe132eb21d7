# vbl_render: environment-map sampling, materials and estimators (header-only, shared with a
# future CUDA back end) and the CPU renderer on Embree; vbl-render.
vbl_add_library(vbl_render
  SOURCES asset_materials.cc cpu/embree_scene.cc cpu/render_frame.cc cpu/smc_reprojection.cc cpu/surface_at_hit.cc mesh_import.cc
          render_sequence.cc scene.cc surface.cc texture.cc
  DEPS vbl_core embree PkgConfig::ASSIMP TBB::tbb)
vbl_add_tool(vbl-render SOURCES tools/render_main.cc DEPS vbl_render)
