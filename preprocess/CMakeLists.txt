# vbl-preprocess: mirror ball -> stabilised lat-long maps.
vbl_add_library(vbl_preprocess
  SOURCES hidden_region.cc latlong_error.cc latlong_remap.cc preprocess.cc track_file.cc
  DEPS vbl_core Eigen3::Eigen)
vbl_add_tool(vbl-preprocess SOURCES tools/preprocess_main.cc DEPS vbl_preprocess)
