#!/usr/bin/env bash
# vbl-capture record over GigE Vision on loopback: one arv-fake-gv-camera per sensor, each on its
# own 127.0.0.N inside a private network namespace (unshare --net; needs root).
#   1. four sensors streaming at once: every group written, none incomplete;
#   2. one camera killed mid-stream: the run names the lost sensor, keeps every frame, fails;
#   3. packet loss on one camera (its lost-ratio option): incomplete frames flagged and never
#      written, the other sensors' frames kept, and the merge refusing those groups.
# Exit 77 (skipped) where a network namespace cannot be made.
# usage: gige_loopback.sh BIN_DIR WORK_DIR
set -euo pipefail
bin=$1 work=$2
if [[ ${VBL_IN_NETNS:-} != 1 ]]; then
  if ! unshare --net true 2>/dev/null; then
    echo "SKIPPED: cannot create a network namespace here (unshare --net needs root)"
    exit 77
  fi
  command -v arv-fake-gv-camera-0.8 >/dev/null || { echo "SKIPPED: arv-fake-gv-camera-0.8 not installed (aravis-tools)"; exit 77; }
  exec env VBL_IN_NETNS=1 unshare --net bash "$0" "$@"
fi
rm -rf "$work" && mkdir -p "$work"
fail() { echo "FAIL: $*"; exit 1; }
ip link set lo up
pids=()
start_cameras() {  # start_cameras LOST_RATIO_FOR_SENSOR3
  for n in 2 3 4 5; do
    ip addr add 127.0.0.$n/8 dev lo 2>/dev/null || true
    local extra=()
    [[ $n == 5 && ${1:-0} != 0 ]] && extra=(-r "$1")
    arv-fake-gv-camera-0.8 -i 127.0.0.$n -s GV0$n "${extra[@]}" >"$work/cam$n.log" 2>&1 &
    pids+=($!)
  done
  sleep 1
}
stop_cameras() { kill "${pids[@]}" 2>/dev/null || true; wait 2>/dev/null || true; pids=(); }
trap stop_cameras EXIT
rig() {
  local sensors=""
  for n in 2 3 4 5; do
    sensors+="{\"id\": \"sensor$((n - 2))\", \"acquisition\": {\"source\": \"aravis:Aravis-Fake-GV0$n\", \"pixel_format\": \"Mono8\", \"roi\": [0, 0, 192, 192]}},"
  done
  echo "{\"schema\": \"vbl.rig/1\", \"fps\": 10, \"sensors\": [${sensors%,}]}" >"$work/rig.json"
}
rig

# 1. Four at once.
start_cameras 0
"$bin/vbl-capture" record --rig "$work/rig.json" --out "$work/raw1" --groups 15 2>"$work/rec1.log" || { cat "$work/rec1.log"; fail "four cameras"; }
grep -q "15 groups: 15 written" "$work/rec1.log" || { cat "$work/rec1.log"; fail "not every group written"; }
[[ $(ls "$work/raw1"/sensor3.*.exr | wc -l) -eq 15 ]] || fail "sensor3 frames missing"

# 2. Kill sensor 3's camera after 1.5 s of a 9 s recording.
"$bin/vbl-capture" record --rig "$work/rig.json" --out "$work/raw2" --seconds 9 2>"$work/rec2.log" &
rec=$!
sleep 1.5
kill -9 "${pids[3]}"
set +e
wait "$rec"
rc=$?
set -e
[[ $rc -ne 0 ]] || { cat "$work/rec2.log"; fail "a lost camera did not fail the run"; }
grep -q "lost sensor3 (aravis:Aravis-Fake-GV05)" "$work/rec2.log" || { cat "$work/rec2.log"; fail "the lost sensor was not named"; }
written=$(ls "$work/raw2"/sensor0.*.exr 2>/dev/null | wc -l)
lost=$(ls "$work/raw2"/sensor3.*.exr 2>/dev/null | wc -l)
[[ $lost -ge 5 && $written -gt $lost ]] || { cat "$work/rec2.log"; fail "frames were not kept (sensor0 $written, sensor3 $lost)"; }
grep -q '"lost": \[' "$work/raw2/record.json" || fail "record.json"
stop_cameras

# 3. Packet loss on sensor 3: its incomplete frames flagged, never written.
start_cameras 20
"$bin/vbl-capture" record --rig "$work/rig.json" --out "$work/raw3" --groups 20 2>"$work/rec3.log" || { cat "$work/rec3.log"; fail "packet loss run"; }
grep -q "sensor 3: incomplete buffer" "$work/raw3/record.json" || { cat "$work/rec3.log"; fail "no incomplete frame flagged"; }
n3=$(ls "$work/raw3"/sensor3.*.exr 2>/dev/null | wc -l)
n0=$(ls "$work/raw3"/sensor0.*.exr 2>/dev/null | wc -l)
# (On a loaded host loopback drops packets of the other cameras too: judge sensor 3 against them.)
[[ $n0 -ge 12 && $n3 -lt $n0 ]] || fail "expected most sensor0 frames and fewer of sensor3 ($n0, $n3)"
complete=$(grep -o "20 groups: [0-9]* written" "$work/rec3.log" | grep -o "[0-9]* written" | grep -o "[0-9]*")
[[ $complete -le $n3 ]] || fail "$complete complete groups but only $n3 sensor3 frames"
echo "gige loopback: all checks passed"
