# vbl-capture: the multi-sensor HDR merge (camera recording through Aravis/V4L2 comes later).
vbl_add_library(vbl_capture SOURCES hdr_merge.cc merge.cc DEPS vbl_core TBB::tbb)
vbl_add_tool(vbl-capture SOURCES tools/capture_main.cc DEPS vbl_capture)
