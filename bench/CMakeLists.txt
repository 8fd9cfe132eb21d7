# Benchmark programs: each prints time and error side by side and writes out/bench/<name>.json.
# Run them with bench/run [NAME...].
vbl_add_library(vbl_bench_common SOURCES common/bench_report.cc common/cycles_script.cc common/plot.cc DEPS vbl_core opencv_core opencv_imgproc opencv_imgcodecs)

vbl_add_tool(bench_exr_io SOURCES exr_io.cc DEPS vbl_bench_common vbl_core OpenImageIO::OpenImageIO)  # the peer it is timed against
vbl_add_tool(bench_preprocess SOURCES preprocess.cc
  DEPS vbl_bench_common vbl_preprocess vbl_fixtures opencv_core opencv_imgproc)
vbl_add_tool(bench_calibrate SOURCES calibrate.cc DEPS vbl_bench_common vbl_calibrate vbl_fixtures)
vbl_add_tool(bench_render SOURCES render.cc render_helmet.cc
  DEPS vbl_bench_common vbl_render vbl_fixtures OpenImageIO::OpenImageIO)  # TextureSystem, the textures' peer
vbl_add_tool(bench_pipeline SOURCES pipeline.cc DEPS vbl_bench_common vbl_pipeline)
vbl_add_tool(bench_capture_merge SOURCES capture_merge.cc DEPS vbl_bench_common vbl_capture vbl_fixtures opencv_core opencv_imgproc opencv_photo)
vbl_add_tool(bench_live SOURCES live.cc live_gige_rig.cc DEPS vbl_bench_common vbl_live vbl_fixtures)
