#!/usr/bin/env bash
# vbl live on a rig of GigE Vision cameras on loopback: each sensor of a take (tiny, 8 frames,
# calibrated by `vbl run --to ground` with truth/ moved aside) served by `vbl-capture serve-gige`
# (Aravis's simulated GigE device) on its own 127.0.0.N inside a private network namespace.
#   1. every frame through (--lossless) with --record: the recorded frames are the take's, bit
#      for bit, and merge -> preprocess -> render on the recorded frames gives the live chain's
#      composites (same estimator and seed; to the half-float precision of the files);
#   2. a camera killed mid-take: the monitor's JSON shows it lost, with why, while the other
#      sensors go on streaming; the run fails naming it.
# Exit 77 (skipped) where a network namespace cannot be made.
# usage: live_gige.sh BIN_DIR WORK_DIR
set -euo pipefail
bin=$1 work=$2
if [[ ${VBL_IN_NETNS:-} != 1 ]]; then
  unshare --net true 2>/dev/null || { echo "SKIPPED: cannot create a network namespace here (unshare --net needs root)"; exit 77; }
  exec env VBL_IN_NETNS=1 unshare --net bash "$0" "$@"
fi
rm -rf "$work" && mkdir -p "$work" && cd "$work"
fail() { echo "FAIL: $*"; exit 1; }
"$bin/vbl-fixture" --preset tiny --set frames=8 --out shot >/dev/null 2>&1 || fail "fixture"
mv shot/truth truth
"$bin/vbl" run shot/shot.json --to ground > calibrate.log 2>&1 || { tail -5 calibrate.log; fail "calibration"; }

ip link set lo up
pids=()
serve() {
  for n in 0 1 2; do
    ip addr add 127.0.0.$((n + 2))/8 dev lo 2>/dev/null || true
    "$bin/vbl-capture" serve-gige --raw "shot/raw/sensor$n.####.exr" --address 127.0.0.$((n + 2)) --serial GV0$n \
      > serve$n.log 2>&1 &
    pids+=($!)
  done
  for n in 0 1 2; do
    for _ in $(seq 50); do grep -q "serving" serve$n.log && break; sleep 0.1; done
    grep -q "serving" serve$n.log || { cat serve$n.log; fail "camera $n did not start"; }
  done
}
stop() { kill "${pids[@]}" 2>/dev/null || true; wait "${pids[@]}" 2>/dev/null || true; pids=(); }
trap stop EXIT
serve
format=$(grep -o "pixel format [A-Za-z0-9]*" serve0.log | head -1 | cut -d' ' -f3)
[[ $format == BayerRG12 ]] || fail "the served pixel format is '$format', the take's is BayerRG12"
# The rig file: the calibration's, each sensor's source its camera.
python3 - "$format" <<'PY'
import json, sys
rig = json.load(open("shot/calib/rig.json"))
for n, s in enumerate(rig["sensors"]):
    s["acquisition"] = {"source": f"aravis:Aravis-Fake-GV0{n}", "pixel_format": sys.argv[1]}
json.dump(rig, open("rig_gige.json", "w"), indent=1)
PY
width=$(python3 -c 'import json; print(json.load(open("shot/calib/plate_camera.json"))["width"])')

# 1. Every frame through, recording; then the offline stages on what was recorded.
timeout 120 "$bin/vbl-live" --rig rig_gige.json --calib shot/calib --plate 'shot/plate/plate.####.exr' --record rec \
  --lossless --frames 8 --out live --no-monitor --preview-width "$width" --map-height 0 --edge-model > live1.log 2>&1 \
  || { cat live1.log; fail "vbl-live on the GigE rig"; }
grep -q "8 composites" live1.log || { cat live1.log; fail "not 8 composites"; }
grep -q ", 0 record drops" live1.log || { cat live1.log; fail "the recorder dropped frames"; }
for s in sensor0 sensor1 sensor2; do
  for f in 0001 0004 0008; do
    oiiotool --diff "rec/$s.$f.exr" "shot/raw/$s.$f.exr" > diff.log 2>&1 || { cat diff.log; fail "recorded $s frame $f is not the take's"; }
  done
done
"$bin/vbl-capture" merge --rig shot/calib/rig.json --raw 'rec/{sensor}.####.exr' --output 'off/hdr/probe.####.exr' --frames 1-8 \
  > offline.log 2>&1 || { cat offline.log; fail "merge"; }
"$bin/vbl-preprocess" --input 'off/hdr/probe.####.exr' --output 'off/env/env.####.exr' --probe shot/calib/probe.json \
  --color shot/calib/color.json --pixel-type float >> offline.log 2>&1 || { cat offline.log; fail "preprocess"; }
"$bin/vbl-render" --shot shot --env 'off/env/env.####.exr' --plate 'shot/plate/plate.####.exr' --out off/render \
  --spp 1 --mis-brdf 4 --mis-light 4 --no-previews >> offline.log 2>&1 || { cat offline.log; fail "render"; }
for f in 0001 0002 0003 0004 0005 0006 0007 0008; do
  # Both are written as half floats: equal to their precision (2^-11 relative), nowhere further.
  oiiotool --fail 0.002 --failpercent 0 --diff "live/comp.$f.exr" "off/render/comp.$f.exr" > diff.log 2>&1 \
    || { cat diff.log; fail "frame $f: the live composite differs from the offline stages'"; }
done

# 2. Kill camera 2 two seconds into a 12 s take: shown lost, the others go on.
timeout 60 "$bin/vbl-live" --rig rig_gige.json --calib shot/calib --plate 'shot/plate/plate.####.exr' --seconds 12 \
  --port 0 --keep-serving --preview-width 160 > live2.log 2>&1 &
live=$!
for _ in $(seq 50); do grep -q "monitor at" live2.log && break; sleep 0.1; done
url=$(grep -o "http://127.0.0.1:[0-9]*/" live2.log | head -1)
[[ -n $url ]] || { cat live2.log; fail "no monitor address"; }
sleep 2
kill -9 "${pids[2]}"
for _ in $(seq 200); do grep -q "the take ended" live2.log && break; sleep 0.1; done
grep -q "the take ended" live2.log || { cat live2.log; fail "the take did not end"; }
curl -sf "${url}api/stats" > stats.json || fail "stats"
kill -INT $live
set +e
wait $live
rc=$?
set -e
[[ $rc -ne 0 ]] || { cat live2.log; fail "a lost camera did not fail the run"; }
grep -q "1 sensor(s) lost" live2.log || { cat live2.log; fail "the summary does not count the lost camera"; }
python3 - <<'PY' || fail "the JSON does not show camera 2 lost while the others stream"
import json
s = json.load(open("stats.json"))["sensors"]
assert s[2]["lost"] and s[2]["lost_reason"], s[2]
assert not s[0]["lost"] and not s[1]["lost"], s
assert s[0]["frames"] > s[2]["frames"] + 60 and s[1]["frames"] > s[2]["frames"] + 60, [x["frames"] for x in s]
print("lost:", s[2]["lost_reason"], "frames:", [x["frames"] for x in s])
PY
echo "live gige: all checks passed"
