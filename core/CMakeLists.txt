configure_file(version.h.in ${CMAKE_BINARY_DIR}/generated/core/version.h @ONLY)

vbl_add_library(vbl_core
  SOURCES
    atomic_file.cc ball_edge_fit.cc ball_finder.cc calibration_files.cc config.cc content_hash.cc cli.cc demo.cc exr_compression.cc exr_metadata.cc
    exr_read.cc exr_write.cc image_io.cc info.cc log.cc progress.cc sanitize.cc sequence.cc
    demo_report.cc shot_run.cc simd.cc tool_paths.cc up_to_date.cc
  DEPS
    OpenEXR::OpenEXR Imath::Imath OpenImageIO::OpenImageIO TBB::tbb nlohmann_json::nlohmann_json
    fmt::fmt spdlog::spdlog CLI11::CLI11 PkgConfig::XXHASH Eigen3::Eigen)
target_include_directories(vbl_core PUBLIC ${CMAKE_BINARY_DIR}/generated)

vbl_add_tool(vbl SOURCES tools/vbl_main.cc DEPS vbl_core)
