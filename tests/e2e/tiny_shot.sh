# Sourced by the vbl run tests: make_tiny_shot BIN_DIR WORK_DIR writes a 12-frame tiny fixture
# shot to WORK_DIR/shot and its shot file, WORK_DIR/shot.json (calibrate, colour from the true
# plate camera, a cheap render).
make_tiny_shot() {
  local bin=$1 work=$2
  "$bin/vbl" fixture --preset tiny --set frames=12 --out "$work/shot" >/dev/null 2>&1
  cat >"$work/shot.json" <<JSON
{"schema": "vbl.shot/1", "folder": "shot",
 "calibrate": {"yaw_deg": 90},
 "color": {"camera": "truth/calib/plate_camera.json"},
 "render": {"spp": 1, "args": ["--mis-brdf", "2", "--mis-light", "2"]}}
JSON
}
