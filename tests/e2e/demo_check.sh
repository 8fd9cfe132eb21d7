#!/usr/bin/env bash
# vbl demo --preset tiny --check: the report's targets decide the exit code. Every row has a
# target; the ones missed are named on stderr and exit 1. This asserts the exact list of misses:
# a target that starts missing fails here, and so does one that starts being met (then update
# this list and the note). Known misses on the tiny preset, from its small images: the
# pose on the ground chart by a hair (0.203 deg for 0.2: the chart's squares are 5-8 px tall at a
# grazing angle); the rig's rotation (0.7 deg for 0.4: the 100 px ball's radius is 0.37 px off,
# and the lights sit near its rim, 3.5 deg a pixel; with the true ball 0.17 deg); the colour
# matrix in the probe's units (the plate sees 8 deg of sky and few colours, so the fit's small
# directions are noise; the held-out ΔE2000 row, what a user sees, is met) and with it the maps'
# irradiance in plate colours (the ground's albedo, measured against the ground chart, is not
# affected).
set -u
bin="$1"
out="$2"
rm -rf "$out"
"$bin/vbl" demo --preset tiny --out "$out" --check > "$out.log" 2>&1
rc=$?
missed=$(grep '^demo: target missed: ' "$out.log" | sed 's/^demo: target missed: //; s/: [0-9.e+-]*[^ ]* > .*//')
expected="calibrate plate: pose: rotation
calibrate rig: rotation probe camera -> plate camera
preprocess + color: maps' upper-hemisphere irradiance (what lights the ground), frame 3, worst channel
calibrate color: matrix (relative Frobenius, in the probe's units)"
fail=0
[[ $rc -eq 1 ]] || { echo "exit code $rc, expected 1 (the known misses)"; fail=1; }
[[ "$missed" == "$expected" ]] || { echo "missed targets:"; echo "$missed"; echo "expected exactly: $expected"; fail=1; }
grep -q '^demo: 17 of 21 targets met$' "$out.log" || { echo "no '17 of 21 targets met' line:"; grep 'targets met' "$out.log"; fail=1; }
# A missed row is red in the report.
grep -q '<tr class=miss><td>calibrate color</td>' "$out/report.html" || { echo "the missed row is not marked in report.html"; fail=1; }
if [[ $fail -ne 0 ]]; then tail -20 "$out.log"; exit 1; fi
echo "demo check: all checks passed"
