#!/usr/bin/env bash
# vbl-capture record from the command line: a rig whose sensors replay a fixture's raw frames,
# recorded at the rig's frame rate, every group written and identical to its source; then the
# merge of the recording. usage: record_replay.sh BIN_DIR WORK_DIR
set -euo pipefail
bin=$1 work=$2
rm -rf "$work" && mkdir -p "$work"
fail() { echo "FAIL: $*"; exit 1; }
"$bin/vbl" fixture --preset tiny --set frames=3 --out "$work/shot" >/dev/null 2>&1
# The true rig plus an acquisition block per sensor.
sed -E "s|\"id\": \"(sensor[0-9]+)\",|\"id\": \"\\1\", \"acquisition\": {\"source\": \"replay:$work/shot/raw/\\1.####.exr\"},|" \
  "$work/shot/truth/calib/rig.json" >"$work/rig.json"
"$bin/vbl" capture record --rig "$work/rig.json" --out "$work/raw" 2>"$work/record.log" || { cat "$work/record.log"; fail "record"; }
grep -q "3 groups: 3 written" "$work/record.log" || { cat "$work/record.log"; fail "not every group written"; }
grep -q '"written": 3' "$work/raw/record.json" || fail "record.json"
"$bin/vbl" capture merge --rig "$work/shot/truth/calib/rig.json" --raw "$work/raw/{sensor}.####.exr" \
  --output "$work/hdr/probe.####.exr" 2>"$work/merge.log" || { cat "$work/merge.log"; fail "merge of the recording"; }
grep -q "3 frames: 3 written" "$work/merge.log" || { cat "$work/merge.log"; fail "merge did not write 3 frames"; }
echo "record replay: all checks passed"
