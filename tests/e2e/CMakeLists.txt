# Command-line tests: the executables run as a user runs them, through CTest.
set(VBL_BIN ${CMAKE_RUNTIME_OUTPUT_DIRECTORY})
set(SHARED ${PROJECT_SOURCE_DIR}/../shared/data)

function(vbl_cli_test name)
  cmake_parse_arguments(ARG "WILL_FAIL" "PASS;FAIL_REGEX" "COMMAND" ${ARGN})
  add_test(NAME ${name} COMMAND ${ARG_COMMAND})
  set_tests_properties(${name} PROPERTIES TIMEOUT 60)
  if(ARG_PASS)
    set_tests_properties(${name} PROPERTIES PASS_REGULAR_EXPRESSION "${ARG_PASS}")
  endif()
  if(ARG_WILL_FAIL)
    set_tests_properties(${name} PROPERTIES WILL_FAIL TRUE)
  endif()
endfunction()

vbl_cli_test(cli.vbl_help COMMAND ${VBL_BIN}/vbl help PASS "info.*demo")
vbl_cli_test(cli.vbl_version COMMAND ${VBL_BIN}/vbl --version PASS "vbl [0-9]+\\.[0-9]+")
vbl_cli_test(cli.info_help COMMAND ${VBL_BIN}/vbl info --help PASS "Examples:")
# Failures: the exit code, and one line on stderr naming the file or value at fault.
set(EXPECT ${CMAKE_CURRENT_SOURCE_DIR}/expect.sh)
vbl_cli_test(cli.unknown_command COMMAND ${EXPECT} 2 "unknown command 'frobnicate'" -- ${VBL_BIN}/vbl frobnicate)
vbl_cli_test(cli.info_missing_file
  COMMAND ${EXPECT} 1 "^vbl info: /nonexistent.exr: no such file$" -- ${VBL_BIN}/vbl info /nonexistent.exr)
vbl_cli_test(cli.info_bad_pattern
  COMMAND ${EXPECT} 1 "more than one frame placeholder" -- ${VBL_BIN}/vbl info "a.##.b.##.exr")
vbl_cli_test(cli.info_bad_range
  COMMAND ${EXPECT} 1 "bad frame range '1-x'" -- ${VBL_BIN}/vbl info "a.####.exr" --frames 1-x)
vbl_cli_test(cli.info_bad_option
  COMMAND ${EXPECT} 2 "--threads" -- ${VBL_BIN}/vbl info --threads -3 x.exr)
# OpenImageIO is a module opened on first use (core/oiio_module.h): no executable links it (it
# cost ~0.4 s a start), and where the module is missing a non-EXR image fails with a clear line.
foreach(tool vbl vbl-capture vbl-calibrate vbl-preprocess vbl-render vbl-fixture)
  vbl_cli_test(cli.no_openimageio_at_start.${tool}
    COMMAND bash -c "readelf -d ${VBL_BIN}/${tool} >/dev/null && ! readelf -d ${VBL_BIN}/${tool} | grep -i openimageio")
endforeach()
# Built for x86-64-v2 or later (cmake/VblArch.cmake), every executable carries the check that
# refuses an older CPU in one line (core/cpu_level_check.cc): dropped from a target, this fails.
if(VBL_ARCH_LEVEL MATCHES "-v[234]$")
  foreach(tool vbl vbl-capture vbl-calibrate vbl-preprocess vbl-render vbl-fixture bench_render)
    vbl_cli_test(cli.cpu_level_check_linked.${tool}
      COMMAND bash -c "nm -C ${VBL_BIN}/${tool} | grep -q RefuseAnOlderCpu")
  endforeach()
endif()
vbl_cli_test(cli.info_without_oiio_module
  COMMAND env VBL_OIIO_MODULE=/nonexistent/libvbl_oiio.so ${EXPECT} 1
    "expect.sh: images other than EXR go through OpenImageIO, whose module could not be opened: /nonexistent/libvbl_oiio.so not found"
    -- ${VBL_BIN}/vbl info ${CMAKE_CURRENT_SOURCE_DIR}/expect.sh)
if(EXISTS ${SHARED})
  vbl_cli_test(cli.info_latlong COMMAND ${VBL_BIN}/vbl info
    ${SHARED}/openexr/MultiResolution_OrientationLatLong.exr PASS "mip-map")
  foreach(damaged NULL_pointer oom_exr heap_overflow_exr
          clusterfuzz-testcase-minimized-openexr_deeptiles_fuzzer-4850238502993920
          clusterfuzz-testcase-minimized-openexr_exrenvmap_fuzzer-6218676477624320)
    # The reader's refusal, never "no such file": a missing corpus must not pass as refused.
    vbl_cli_test(cli.info_damaged.${damaged}
      COMMAND ${EXPECT} 1 "vbl info: .*${damaged}: (not a readable OpenEXR file|part [0-9]+: )" --
        ${VBL_BIN}/vbl info ${SHARED}/openexr/damaged/${damaged})
  endforeach()
else()
  # Without ../shared/data the damaged-file and real-data tests do not exist: under CI that is
  # a failure, not a smaller suite that passes.
  vbl_cli_test(cli.shared_data_present
    COMMAND sh -c "echo '${SHARED} is missing: the damaged-file and real-data tests did not run'; [ -z \"$CI\" ]")
endif()
add_test(NAME cli.info_sequence
  COMMAND ${CMAKE_COMMAND} -DVBL_BIN=${VBL_BIN} -DWORK=${CMAKE_CURRENT_BINARY_DIR}/info_sequence
          -P ${CMAKE_CURRENT_SOURCE_DIR}/info_sequence.cmake)
add_test(NAME cli.demo_runs COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/demo_check.sh ${VBL_BIN} ${CMAKE_CURRENT_BINARY_DIR}/demo)
set_tests_properties(cli.demo_runs PROPERTIES TIMEOUT 600 PASS_REGULAR_EXPRESSION "demo check: all checks passed")
add_test(NAME cli.moving_shot COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/moving_shot.sh ${VBL_BIN} ${CMAKE_CURRENT_BINARY_DIR}/moving_shot)
set_tests_properties(cli.moving_shot PROPERTIES TIMEOUT 600 PASS_REGULAR_EXPRESSION "moving shot: all checks passed")

# vbl-fixture
vbl_cli_test(cli.fixture_help COMMAND ${VBL_BIN}/vbl-fixture --help PASS "--preset tiny --seed 1")
vbl_cli_test(cli.fixture_bad_preset
  COMMAND ${EXPECT} 1 "^vbl-fixture: unknown preset 'huge' \\(allowed: camera, demo, demo-moving, tiny, tiny-moving\\)$" -- ${VBL_BIN}/vbl-fixture --preset huge --out x)
vbl_cli_test(cli.fixture_bad_value
  COMMAND ${EXPECT} 1 "/sensors/list/0/nd: 2 is out of range" -- ${VBL_BIN}/vbl-fixture --set "sensors.list=[{\"nd\":2}]" --out x)
vbl_cli_test(cli.fixture_ball_too_big
  COMMAND ${EXPECT} 1 "probe.ball_radius_px: 900 is larger than the image allows" -- ${VBL_BIN}/vbl-fixture --set probe.ball_radius_px=900 --out x)
vbl_cli_test(cli.fixture_print_params COMMAND ${VBL_BIN}/vbl-fixture --preset demo --print-params PASS "\"schema\": \"vbl.fixture/1\"")
add_test(NAME cli.fixture_via_front COMMAND ${VBL_BIN}/vbl fixture --preset tiny --set frames=2 --out ${CMAKE_CURRENT_BINARY_DIR}/fixture_front)

# vbl-preprocess on a tiny fixture shot, through the front command.
add_test(NAME cli.preprocess_shot
  COMMAND sh -c "${VBL_BIN}/vbl fixture --preset tiny --set frames=2 --out ${CMAKE_CURRENT_BINARY_DIR}/pre && ${VBL_BIN}/vbl preprocess --input '${CMAKE_CURRENT_BINARY_DIR}/pre/truth/probe.####.exr' --probe ${CMAKE_CURRENT_BINARY_DIR}/pre/truth/calib/probe.json --color ${CMAKE_CURRENT_BINARY_DIR}/pre/truth/calib/color.json --output '${CMAKE_CURRENT_BINARY_DIR}/pre/env/env.####.exr' --size 256x128 && ${VBL_BIN}/vbl info '${CMAKE_CURRENT_BINARY_DIR}/pre/env/env.####.exr'")
set_tests_properties(cli.preprocess_shot PROPERTIES PASS_REGULAR_EXPRESSION "2 frames on disk.*256 x 128")
vbl_cli_test(cli.preprocess_help COMMAND ${VBL_BIN}/vbl-preprocess --help PASS "--probe calib/probe.json")
# Options that size an allocation are bounded before anything is allocated.
vbl_cli_test(cli.preprocess_size_bounded
  COMMAND ${EXPECT} 1 "--size 60000x30000: at most 134217728 pixels" --
    ${VBL_BIN}/vbl-preprocess --input "a.####.exr" --output "b.####.exr" --probe p.json --size 60000x30000)
vbl_cli_test(cli.render_spp_bounded
  COMMAND ${EXPECT} 2 "--spp: Value 4096 not in range 1 to 1024" -- ${VBL_BIN}/vbl-render --spp 4096 --shot x)
vbl_cli_test(cli.render_mis_bounded
  COMMAND ${EXPECT} 2 "--mis-light: Value 100000 not in range 0 to 4096" -- ${VBL_BIN}/vbl-render --mis-light 100000 --shot x)
vbl_cli_test(cli.preprocess_missing_probe
  COMMAND ${EXPECT} 1 "calib.probe.json: cannot open" -- ${VBL_BIN}/vbl-preprocess --input "a.####.exr" --probe /nonexistent/calib/probe.json --output "b.####.exr")
vbl_cli_test(cli.preprocess_bad_size
  COMMAND ${EXPECT} 1 "--size 300x100: a lat-long map is twice as wide as high" -- ${VBL_BIN}/vbl-preprocess --input "a.####.exr" --probe p.json --output "b.####.exr" --size 300x100)

# vbl-calibrate
vbl_cli_test(cli.calibrate_help COMMAND ${VBL_BIN}/vbl-calibrate --help PASS "sensors.*register.*probe.*color")
vbl_cli_test(cli.calibrate_no_mode COMMAND ${EXPECT} 2 "subcommand" -- ${VBL_BIN}/vbl-calibrate)
vbl_cli_test(cli.calibrate_bad_folder
  COMMAND ${EXPECT} 1 "/nonexistent/calib: no such capture folder" -- ${VBL_BIN}/vbl-calibrate sensors --captures /nonexistent/calib --rig r.json)
vbl_cli_test(cli.calibrate_bad_loss
  COMMAND ${EXPECT} 2 "--loss" -- ${VBL_BIN}/vbl-calibrate color --env a --plate b --camera c --loss l2)

# vbl-render
vbl_cli_test(cli.render_help COMMAND ${VBL_BIN}/vbl-render --help PASS "--estimator")
vbl_cli_test(cli.render_bad_spp
  COMMAND ${EXPECT} 1 "--spp 3: must be a square" -- ${VBL_BIN}/vbl-render --scene s.json --env "e.####.exr" --spp 3)
vbl_cli_test(cli.render_no_scene COMMAND ${EXPECT} 1 "--scene or --shot is required" -- ${VBL_BIN}/vbl-render --env "e.####.exr")
vbl_cli_test(cli.render_smc_no_target_error
  COMMAND ${EXPECT} 1 "--target-error does not combine with --estimator smc" -- ${VBL_BIN}/vbl-render --scene s.json --env "e.####.exr" --estimator smc --target-error 0.1)
vbl_cli_test(cli.render_bad_smc_n COMMAND ${EXPECT} 2 "--smc-n" -- ${VBL_BIN}/vbl-render --scene s.json --env "e.####.exr" --smc-n 0)
vbl_cli_test(cli.render_bad_source COMMAND ${EXPECT} 2 "--bis-source" -- ${VBL_BIN}/vbl-render --scene s.json --env "e.####.exr" --bis-source sky)
vbl_cli_test(cli.render_bad_env_sampler COMMAND ${EXPECT} 2 "--env-sampler" -- ${VBL_BIN}/vbl-render --scene s.json --env "e.####.exr" --env-sampler walker)
# SMC across a short sequence, candidates from the mixture, then a rerun that skips every frame.
add_test(NAME cli.render_smc_shot
  COMMAND sh -c "${VBL_BIN}/vbl fixture --preset tiny --set frames=3 --out ${CMAKE_CURRENT_BINARY_DIR}/smc && mkdir -p ${CMAKE_CURRENT_BINARY_DIR}/smc/calib && cp ${CMAKE_CURRENT_BINARY_DIR}/smc/truth/calib/plate_camera.json ${CMAKE_CURRENT_BINARY_DIR}/smc/calib/ && echo '{\"schema\": \"vbl.ground/1\", \"albedo\": [0.35, 0.33, 0.3]}' > ${CMAKE_CURRENT_BINARY_DIR}/smc/calib/ground.json && ${VBL_BIN}/vbl render --shot ${CMAKE_CURRENT_BINARY_DIR}/smc --env '${CMAKE_CURRENT_BINARY_DIR}/smc/truth/env.####.exr' --estimator smc --smc-source mix --smc-n 4 && ${VBL_BIN}/vbl render --shot ${CMAKE_CURRENT_BINARY_DIR}/smc --env '${CMAKE_CURRENT_BINARY_DIR}/smc/truth/env.####.exr' --estimator smc --smc-source mix --smc-n 4")
set_tests_properties(cli.render_smc_shot PROPERTIES PASS_REGULAR_EXPRESSION "3 frames: 0 written, 3 skipped" TIMEOUT 120)

# vbl run: a whole take, its rerun, kill -9 and resume, bad shot files, a failing stage.
add_test(NAME cli.run_shot COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_shot.sh ${VBL_BIN} ${CMAKE_CURRENT_BINARY_DIR}/run_shot)
set_tests_properties(cli.run_shot PROPERTIES PASS_REGULAR_EXPRESSION "vbl run: all checks passed" TIMEOUT 300)
vbl_cli_test(cli.run_help COMMAND ${VBL_BIN}/vbl run --help PASS "--from")
vbl_cli_test(cli.run_missing_file COMMAND ${EXPECT} 1 "nope.json: cannot open" -- ${VBL_BIN}/vbl run nope.json)

# vbl run --slurm against a single-node Slurm the test starts (skipped where it cannot).
add_test(NAME cli.run_slurm COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/slurm_run.sh ${VBL_BIN} ${CMAKE_CURRENT_BINARY_DIR}/slurm_run ${PROJECT_SOURCE_DIR}/scripts)
set_tests_properties(cli.run_slurm PROPERTIES PASS_REGULAR_EXPRESSION "all checks passed" SKIP_RETURN_CODE 77 TIMEOUT 400 RUN_SERIAL TRUE)

# vbl-capture record: a replay rig through the command line; a rig without sources.
vbl_cli_test(cli.record_help COMMAND ${VBL_BIN}/vbl-capture record --help PASS "--groups")
vbl_cli_test(cli.record_missing_rig COMMAND ${EXPECT} 1 "nope.json: cannot open" -- ${VBL_BIN}/vbl-capture record --rig nope.json --out x)
add_test(NAME cli.record_replay COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/record_replay.sh ${VBL_BIN} ${CMAKE_CURRENT_BINARY_DIR}/record_replay)
set_tests_properties(cli.record_replay PROPERTIES PASS_REGULAR_EXPRESSION "record replay: all checks passed" TIMEOUT 120)
# GigE Vision on loopback: four fake GV cameras in a private network namespace (skipped without root).
add_test(NAME cli.record_gige_loopback COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/gige_loopback.sh ${VBL_BIN} ${CMAKE_CURRENT_BINARY_DIR}/gige)
set_tests_properties(cli.record_gige_loopback PROPERTIES PASS_REGULAR_EXPRESSION "all checks passed" SKIP_RETURN_CODE 77 TIMEOUT 180 RUN_SERIAL TRUE)

# vbl live's monitor page in headless Chromium (tests/e2e/live_page.sh); skipped without chromium.
add_test(NAME cli.live_page COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/live_page.sh ${VBL_BIN} ${CMAKE_CURRENT_BINARY_DIR}/live_page)
set_tests_properties(cli.live_page PROPERTIES PASS_REGULAR_EXPRESSION "live page: all checks passed" SKIP_RETURN_CODE 77 TIMEOUT 240)

# vbl live on GigE Vision cameras served on loopback (tests/e2e/live_gige.sh): the composites equal
# the offline stages' on the recorded frames; a killed camera shown lost. Needs unshare --net.
add_test(NAME cli.live_gige COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/live_gige.sh ${VBL_BIN} ${CMAKE_CURRENT_BINARY_DIR}/live_gige)
set_tests_properties(cli.live_gige PROPERTIES PASS_REGULAR_EXPRESSION "live gige: all checks passed" SKIP_RETURN_CODE 77 TIMEOUT 180 RUN_SERIAL TRUE)
