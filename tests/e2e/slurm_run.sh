#!/usr/bin/env bash
# vbl run --slurm against a real single-node Slurm started here (scripts/slurm-local): every
# frame rendered through job arrays, the ball track merged across tasks, and a task that fails
# (a raw frame and its merge removed) retried, reported and failing the run. Exit 77 (skipped) where Slurm
# cannot start on this machine.
# usage: slurm_run.sh BIN_DIR WORK_DIR SCRIPTS_DIR
set -euo pipefail
bin=$1 work=$2 scripts=$3
rm -rf "$work"
mkdir -p "$work"
fail() { echo "FAIL: $*"; exit 1; }
if ! "$scripts/slurm-local" start "$work/slurm" >"$work/slurm-start.log" 2>&1; then
  echo "SKIPPED: a local Slurm cannot start here: $(tail -1 "$work/slurm-start.log")"
  exit 77
fi
trap '"$scripts/slurm-local" stop "$work/slurm"' EXIT
export SLURM_CONF=$work/slurm/slurm.conf

source "$(dirname "${BASH_SOURCE[0]}")/tiny_shot.sh"
make_tiny_shot "$bin" "$work"
"$bin/vbl" run "$work/shot.json" --slurm --chunk 5 >"$work/farm1.log" 2>&1 || { cat "$work/farm1.log"; fail "farm run"; }
grep -q "every task done" "$work/farm1.log" || fail "no final report"
[[ $(grep -c "): ok" "$work/farm1.log") -eq 8 ]] || { cat "$work/farm1.log"; fail "expected 8 tasks ok (1 + 3 + 1 + 3)"; }
for f in $(seq -f %04g 1 12); do
  [[ -f $work/shot/render/comp.$f.exr ]] || fail "render/comp.$f.exr missing"
done
frames=$(grep -c '"frame":' "$work/shot/env/track.json")
[[ $frames -eq 12 ]] || fail "track.json holds $frames frames, not 12 (tasks overwrote each other)"

# A task that cannot succeed: retried once, reported with its log, the run fails.
rm "$work/shot/raw/sensor0.0007.exr" "$work/shot/hdr/probe.0007.exr"  # the merge records an incomplete group; preprocess then lacks frame 7
set +e
"$bin/vbl" run "$work/shot.json" --slurm --chunk 5 --retries 1 --frames 1-12 --from capture --to preprocess >"$work/farm2.log" 2>&1
rc=$?
set -e
[[ $rc -ne 0 ]] || { cat "$work/farm2.log"; fail "a failed task did not fail the run"; }
grep -q "task   1 (frames 6-10): FAILED (exit 1), 2 attempt(s)" "$work/farm2.log" || { cat "$work/farm2.log"; fail "the failed task was not retried and reported"; }
grep -q "task   0 (frames 1-5): ok" "$work/farm2.log" || fail "the other tasks were not reported"
grep -q "1 task(s) of capture..preprocess failed after 1 retry" "$work/farm2.log" || fail "no failure summary"
echo "vbl run --slurm: all checks passed"
