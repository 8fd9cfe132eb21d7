# vbl_live: the on-set preview, the one place that links every stage library (the stages stay
# independent of each other); vbl-live.
pkg_check_modules(HTTPLIB QUIET IMPORTED_TARGET cpp-httplib)
vbl_require(HTTPLIB_FOUND libcpp-httplib-dev)
vbl_add_library(vbl_live SOURCES live_chain.cc live_stats.cc monitor_server.cc preview_arena.cc
  DEPS vbl_capture vbl_preprocess vbl_render vbl_core PkgConfig::HTTPLIB opencv_core opencv_imgproc opencv_imgcodecs)
vbl_add_tool(vbl-live SOURCES tools/live_main.cc DEPS vbl_live)
