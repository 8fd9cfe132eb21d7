# Sourced by the vbl run tests: make_tiny_shot BIN_DIR WORK_DIR writes a 12-frame tiny fixture
# shot to WORK_DIR/shot and its shot file, WORK_DIR/shot.json: what the rig owner knows (the
# ball's reflectance, the charts' sizes, as the fixture's own shot.json gives them), every
# calibration measured from the captures, a cheap render. Nothing under truth/ is named.
make_tiny_shot() {
  local bin=$1 work=$2
  "$bin/vbl" fixture --preset tiny --set frames=12 --out "$work/shot" >/dev/null 2>&1
  grep -q '"ball_reflectance": 0.7' "$work/shot/shot.json" || { echo "make_tiny_shot: the fixture's shot.json changed"; return 1; }
  cat >"$work/shot.json" <<JSON
{"schema": "vbl.shot/1", "folder": "shot",
 "calibrate": {"ball_reflectance": 0.7, "ground_chart": {"cols": 7, "rows": 4, "square_m": 0.4, "white_reflectance": 0.9},
               "view_board": {"cols": 7, "rows": 4}},
 "render": {"spp": 1, "args": ["--mis-brdf", "2", "--mis-light", "2"]}}
JSON
}
