#!/usr/bin/env bash
# A moving take end to end (issue 28): vbl demo --preset tiny-moving runs the tiny-moving shot
# (the rig dollies 1 m and pans 15 degrees; the matchmove's solve in track/plate.chan) with
# truth/ moved aside, and reports against the truth. Checked here: the stages followed the
# track (every map records the probe pose it used, the render was given the track), the report
# has the track, map-rotation and world-fixed-object rows, and the exact list of misses. Known
# misses on the tiny preset: the four of the still tiny shot (tests/e2e/demo_check.sh: the pose
# on the ground chart by a hair, the rig's rotation, the colour matrix and with it the maps'
# irradiance); the maps' rotation, which is the rig's rotation error (0.70 deg) plus the track's
# (0.02 deg); the object's centroid, which is the chart pose's 0.2 deg at the plate's 4.3 px a
# degree (with the true calibration the centroid follows within 0.5 px:
# tests/render/moving_test.cc); and the tracked ball centre with the maps' error after it (a
# light along the ball's rim in two frames pulls the 100 px ball's edge fit 0.9 px).
set -u
bin="$1"
out="$2"
rm -rf "$out"
"$bin/vbl" demo --preset tiny-moving --out "$out" --check > "$out.log" 2>&1
rc=$?
fail=0
missed=$(grep '^demo: target missed: ' "$out.log" | sed 's/^demo: target missed: //; s/: [0-9.e+-]*[^ ]* > .*//')
expected="calibrate plate: pose: rotation
calibrate rig: rotation probe camera -> plate camera
preprocess + color: maps' upper-hemisphere irradiance (what lights the ground), frame 3, worst channel
calibrate color: matrix (relative Frobenius, in the probe's units)
preprocess: tracked ball centre, RMS over frames
preprocess + color: lat-long map in plate colours against the truth through the true plate transform: median texel error once scaled by the median ratio, median frame
preprocess: maps' rotation (vbl:probe_to_world) against the true probe pose at each frame, worst frame
render: object's projected centroid against a render through the true calibration and track, RMS over frames"
[[ $rc -eq 1 ]] || { echo "exit code $rc, expected 1 (the known misses)"; fail=1; }
[[ "$missed" == "$expected" ]] || { printf 'missed targets:\n%s\nexpected exactly:\n%s\n' "$missed" "$expected"; fail=1; }
grep -q '^demo: 15 of 23 targets met$' "$out.log" || { echo "no '15 of 23 targets met' line:"; grep 'targets met' "$out.log"; fail=1; }
# The input's own error is shown, without a target.
grep -q "<tr class=info><td>track (input)</td>" "$out/report.html" || { echo "no track (input) rows"; fail=1; }
# Every map says which probe pose made it, and they differ along the pan.
first=$("$bin/vbl" info "$out/shot/env/env.0001.exr" 2>/dev/null | grep 'vbl:probe_to_world' | head -1)
last=$("$bin/vbl" info "$out/shot/env/env.0005.exr" 2>/dev/null | grep 'vbl:probe_to_world' | head -1)
[[ -n "$first" && -n "$last" && "$first" != "$last" ]] || { echo "maps without a per-frame vbl:probe_to_world: '$first' '$last'"; fail=1; }
# Nothing under truth/ was read: the demo moved it aside for the take and back after.
[[ -f "$out/shot/truth/track/plate.chan" && ! -e "$out/.truth-aside" ]] || { echo "truth/ not back in place"; fail=1; }
# The composites exist for every frame.
for f in 0001 0002 0003 0004 0005; do
  [[ -f "$out/shot/render/comp.$f.exr" ]] || { echo "no composite of frame $f"; fail=1; }
done
if [[ $fail -ne 0 ]]; then tail -20 "$out.log"; exit 1; fi
echo "moving shot: all checks passed"
