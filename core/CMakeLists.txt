configure_file(version.h.in ${CMAKE_BINARY_DIR}/generated/core/version.h @ONLY)

vbl_add_library(vbl_core
  SOURCES
    color_space.cc atomic_file.cc ball_edge_fit.cc ball_finder.cc calibration_files.cc camera_track.cc camera_track_assimp.cc isolated_child.cc track_options.cc config.cc content_hash.cc cli.cc exr_compression.cc exr_metadata.cc
    exr_checksum.cc exr_chunks.cc exr_read.cc exr_write.cc image_io.cc info.cc log.cc progress.cc raw_format.cc rgb_frame.cc sanitize.cc sequence.cc
    simd.cc tool_paths.cc up_to_date.cc
  DEPS
    OpenEXR::OpenEXR OpenEXR::OpenEXRCore Imath::Imath TBB::tbb nlohmann_json::nlohmann_json
    fmt::fmt spdlog::spdlog CLI11::CLI11 PkgConfig::XXHASH PkgConfig::ASSIMP PkgConfig::OCIO Eigen3::Eigen ${CMAKE_DL_LIBS})
target_include_directories(vbl_core PUBLIC ${CMAKE_BINARY_DIR}/generated)
# vbl's OCIO config, where core/color_space.cc looks first (share/vbl/ocio beside bin/), and the
# source tree's as the fallback of a build run from elsewhere.
configure_file(ocio/config.ocio ${CMAKE_BINARY_DIR}/share/vbl/ocio/config.ocio COPYONLY)
target_compile_definitions(vbl_core PRIVATE VBL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# OpenImageIO in a module of its own, opened by core/image_io.cc on first use (core/oiio_module.h:
# linked into every executable it cost ~0.4 s a start). Built with core so that every program
# that can open it finds it in build/lib.
add_library(vbl_oiio MODULE oiio_module.cc)
target_include_directories(vbl_oiio PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(vbl_oiio PRIVATE OpenImageIO::OpenImageIO)
set_target_properties(vbl_oiio PROPERTIES PREFIX "lib" OUTPUT_NAME vbl_oiio)
add_dependencies(vbl_core vbl_oiio)

# Linked into every executable by vbl_add_tool and vbl_add_test: refuses a CPU below
# VBL_X86_LEVEL in one line (cmake/VblArch.cmake), itself compiled for the baseline.
add_library(vbl_cpu_check OBJECT cpu_level_check.cc)
if(VBL_ARCH_LEVEL MATCHES "-v[234]$")
  set_source_files_properties(cpu_level_check.cc PROPERTIES COMPILE_OPTIONS -march=x86-64)
  target_compile_definitions(vbl_cpu_check PRIVATE VBL_CPU_LEVEL="${VBL_ARCH_LEVEL}")
endif()

