# vbl-capture: recording from camera streams (Aravis, V4L2, replay) and the multi-sensor HDR merge.
find_package(PkgConfig REQUIRED)
pkg_check_modules(ARAVIS REQUIRED IMPORTED_TARGET aravis-0.8)
pkg_check_modules(V4LCONVERT REQUIRED IMPORTED_TARGET libv4lconvert)
vbl_add_library(vbl_capture SOURCES fake_camera_buffer.cc frame_source.cc frame_sync.cc gige_serve.cc hdr_merge.cc merge.cc merge_efficiency.cc merge_lpa.cc merge_ml.cc sample_model.cc recorder.cc v4l2_camera.cc
  DEPS vbl_core TBB::tbb PkgConfig::ARAVIS PkgConfig::V4LCONVERT)
vbl_add_tool(vbl-capture SOURCES tools/capture_main.cc DEPS vbl_capture)
