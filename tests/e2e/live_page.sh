#!/usr/bin/env bash
# vbl live's monitor page in headless Chromium (Debian's chromium): a replayed take (tiny, 60
# frames at 6 frames/s, calibrated by `vbl run --to ground` with truth/ moved aside) with the
# page open.
#   1. while the take runs, the page's images reload and its frame number moves on;
#   2. once it has ended (--keep-serving), every number the page shows equals the JSON's;
#   3. the token is enforced (401 without it).
# With VBL_LIVE_SCREENSHOT=path, the page is also saved as a PNG (the README's picture).
# Exit 77 (skipped) without chromium.
# usage: live_page.sh BIN_DIR WORK_DIR
set -euo pipefail
bin=$1 work=$2
command -v chromium >/dev/null || { echo "SKIPPED: chromium not installed"; exit 77; }
rm -rf "$work" && mkdir -p "$work"
fail() { echo "FAIL: $*"; [[ -f "$work/live.log" ]] && tail -5 "$work/live.log"; exit 1; }
"$bin/vbl-fixture" --preset tiny --set frames=60 --out "$work/shot" >/dev/null 2>&1 || fail "fixture"
mv "$work/shot/truth" "$work/truth"
"$bin/vbl" run "$work/shot/shot.json" --to ground > "$work/calibrate.log" 2>&1 || { tail -5 "$work/calibrate.log"; fail "calibration"; }

token=t0ken
"$bin/vbl-live" --replay "$work/shot" --fps 6 --port 0 --token "$token" --keep-serving --preview-width 320 \
  > "$work/live.log" 2>&1 &
live=$!
trap 'kill -INT $live 2>/dev/null || true' EXIT
for _ in $(seq 50); do grep -q "monitor at" "$work/live.log" && break; sleep 0.1; done
url=$(grep -o "http://127.0.0.1:[0-9]*/" "$work/live.log" | head -1)
[[ -n $url ]] || fail "no monitor address in the log"
page="${url}?token=$token"
dom() { timeout 60 chromium --headless --no-sandbox --disable-gpu --disable-dev-shm-usage --virtual-time-budget=2500 \
          --dump-dom "$page" 2>/dev/null; }
frame_of() { grep -o '<span id="frame">frame [0-9]*' | grep -o '[0-9]*$'; }

# 1. While it runs: the images reload and the frame moves on.
if [[ -n ${VBL_LIVE_SCREENSHOT:-} ]]; then  # while it runs (the README's picture)
  timeout 60 chromium --headless --no-sandbox --disable-gpu --disable-dev-shm-usage --hide-scrollbars --window-size=1360,900 \
    --virtual-time-budget=1500 --screenshot="$VBL_LIVE_SCREENSHOT" "$page" >/dev/null 2>&1 || fail "screenshot"
fi
dom > "$work/dom1.html"
sleep 1
dom > "$work/dom2.html"
loads=$(grep -o 'id="composite"[^>]*data-loads="[0-9]*"' "$work/dom2.html" | grep -o '[0-9]*"$' | tr -d '"')
[[ ${loads:-0} -ge 2 ]] || fail "the composite did not reload (loads: ${loads:-none})"
f1=$(frame_of < "$work/dom1.html") f2=$(frame_of < "$work/dom2.html")
[[ -n $f1 && -n $f2 && $f2 -gt $f1 ]] || fail "the page's frame did not move on ($f1, $f2)"
for img in probe map; do
  grep -q "id=\"$img\"[^>]*data-loads=\"[1-9]" "$work/dom2.html" || fail "the $img image never loaded"
done

# 2. After the take: the page's numbers are the JSON's.
for _ in $(seq 200); do grep -q "the take ended" "$work/live.log" && break; sleep 0.1; done
grep -q "the take ended" "$work/live.log" || fail "the take did not end"
dom > "$work/dom3.html"
curl -sf "${url}api/stats?token=$token" > "$work/stats.json" || fail "stats"
python3 - "$work/dom3.html" "$work/stats.json" <<'PY' || fail "the page's numbers differ from the JSON"
import json, re, sys
dom, stats = open(sys.argv[1]).read(), json.load(open(sys.argv[2]))
def check(what, shown, want):
    if shown != want:
        print(f"{what}: the page shows {shown!r}, the JSON has {want!r}"); sys.exit(1)
check("frame", re.search(r'<span id="frame">frame (\d+)', dom).group(1), str(stats["frame"]))
check("composites", re.search(r'data-composites="(\d+)"', dom).group(1), str(stats["composites"]))
drops = re.search(r'<span id="drops">(\d+) preview drops, (\d+) record drops, (\d+) incomplete groups', dom)
check("drops", drops.groups(), (str(stats["preview_drops"]), str(stats["record_drops"]), str(stats["incomplete_groups"])))
rows = re.findall(r'<tr data-sensor="([^"]+)"[^>]*><td>[^<]*</td><td>([^<]*)</td><td>(\d+)</td><td>([^<]*)</td><td>([^<]*)</td>', dom)
check("sensors", [r[0] for r in rows], [s["id"] for s in stats["sensors"]])
for (sid, fps, frames, clipped, dark), s in zip(rows, stats["sensors"]):
    check(sid + " frames", int(frames), s["frames"])
    check(sid + " clipped", clipped, f'{s["clipped_pct"]:.2f}')
    check(sid + " below floor", dark, f'{s["below_floor_pct"]:.2f}')
PY
[[ $(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["composites"])' "$work/stats.json") -ge 5 ]] || fail "too few composites"

# 3. The token.
code=$(curl -s -o /dev/null -w "%{http_code}" "${url}api/stats")
[[ $code == 401 ]] || fail "a request without the token got $code"
kill -INT $live
wait $live || true
grep -q "vbl-live: .* composites in" "$work/live.log" || fail "no summary"
echo "live page: all checks passed"
