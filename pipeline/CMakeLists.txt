# vbl_pipeline: the layer above the stages — the whole-take runner (`vbl run`: planning, local
# running, Slurm), the demo and its report — and the `vbl` front command. It runs the stage
# executables as child processes and links no stage library: core only.
vbl_add_library(vbl_pipeline SOURCES shot_plan.cc shot_local.cc shot_slurm.cc shot_command.cc demo.cc demo_report.cc
  demo_report_track.cc DEPS vbl_core)
vbl_add_tool(vbl SOURCES tools/vbl_main.cc DEPS vbl_pipeline)
