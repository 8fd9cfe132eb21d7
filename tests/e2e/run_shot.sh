#!/usr/bin/env bash
# vbl run end to end on a tiny fixture shot: a full run; a rerun that redoes nothing; a kill -9
# mid-run and a rerun that finishes, keeping every frame finished before the kill untouched and
# leaving no temporary file; bad shot files and a failing stage stopping the run.
# usage: run_shot.sh BIN_DIR WORK_DIR
set -euo pipefail
bin=$1 work=$2
rm -rf "$work"
mkdir -p "$work"
fail() { echo "FAIL: $*"; exit 1; }

source "$(dirname "${BASH_SOURCE[0]}")/tiny_shot.sh"
make_tiny_shot "$bin" "$work"

# 0. --dry-run prints the plan and writes nothing, even where the run would generate a file
# (the replay rig of a record step) or farm scripts (--slurm).
sed 's/"calibrate"/"capture": {"replay": true}, "calibrate"/' "$work/shot.json" >"$work/replay.json"
touch "$work/before"
"$bin/vbl" run "$work/replay.json" --dry-run >"$work/dry.log" 2>&1 || { cat "$work/dry.log"; fail "dry run"; }
"$bin/vbl" run "$work/replay.json" --dry-run --slurm >>"$work/dry.log" 2>&1 || { cat "$work/dry.log"; fail "slurm dry run"; }
grep -q "vbl-capture record --rig" "$work/dry.log" || fail "dry run: no record step printed"
grep -q "^sbatch " "$work/dry.log" || fail "slurm dry run: no sbatch line printed"
if [[ -e $work/shot/.vbl-run ]]; then fail "dry run wrote $work/shot/.vbl-run"; fi
[[ -z $(find "$work/shot" -newer "$work/before" -print -quit) ]] || fail "dry run wrote into the shot"
rm "$work/replay.json" "$work/before"

# 1. The whole take, with the fixture's answers out of the shot folder: no stage may need them.
mv "$work/shot/truth" "$work/truth.away"
"$bin/vbl" run "$work/shot.json" >"$work/run1.log" 2>&1 || { mv "$work/truth.away" "$work/shot/truth"; cat "$work/run1.log"; fail "first run (truth/ moved away)"; }
mv "$work/truth.away" "$work/shot/truth"
for f in calib/plate_camera.json calib/ground.json calib/probe.json; do
  [[ -f $work/shot/$f ]] || fail "$f not written by the run"
done
for f in $(seq -f %04g 1 12); do
  [[ -f $work/shot/render/comp.$f.exr ]] || fail "render/comp.$f.exr missing"
done
grep -q "7 step(s) ran" "$work/run1.log" || fail "not every step ran"
# ... and the files hold what they should, not only exist: every frame of each sequence intact
# (its chunks and its checksum, vbl info), the right size, and the composite differs from the
# plate where the object and its shadow went in (a run that copied the plate would pass a
# test of existence).
for seq in hdr/probe env/env render/comp; do
  "$bin/vbl" info "$work/shot/$seq.####.exr" >"$work/info.log" 2>&1 || { cat "$work/info.log"; fail "$seq: vbl info found a problem"; }
  [[ $(grep -c "checksum ok" "$work/info.log") -eq 12 ]] || { cat "$work/info.log"; fail "$seq: not 12 intact frames"; }
done
oiiotool "$work/shot/render/comp.0006.exr" "$work/shot/plate/plate.0006.exr" --diff >"$work/diff.log" 2>&1 || true
changed=$(sed -n 's/.* pixels (\([0-9.]*\)%) over.*/\1/p' "$work/diff.log" | head -1)
awk -v c="${changed:-0}" 'BEGIN { exit !(c > 1 && c < 60) }' || { cat "$work/diff.log"; fail "the composite changed ${changed:-0}% of the plate (the object and its shadow: 1-60%)"; }

# 2. A rerun redoes nothing.
"$bin/vbl" run "$work/shot.json" >"$work/run2.log" 2>&1 || { cat "$work/run2.log"; fail "second run"; }
grep -q "calibrate *up to date" "$work/run2.log" || fail "calibrate redone"
grep -q "color *up to date" "$work/run2.log" || fail "color redone"
if grep -E "[1-9][0-9]* written" "$work/run2.log"; then fail "a frame stage rewrote frames"; fi

# 2b. A changed plate frame refits the colour (the fit reads the plate and preprocess's maps,
# which its record now hashes), and what follows from it.
cp "$work/shot/plate/plate.0002.exr" "$work/shot/plate/plate.0001.exr"
"$bin/vbl" run "$work/shot.json" >"$work/run2b.log" 2>&1 || { cat "$work/run2b.log"; fail "run after a plate change"; }
grep -q "color *fit the colour" "$work/run2b.log" || { cat "$work/run2b.log"; fail "a changed plate did not refit the colour"; }

# 3. kill -9 in the middle, then resume.
rm -rf "$work/shot/env" "$work/shot/env_nocolor" "$work/shot/render" "$work/shot/hdr"
setsid "$bin/vbl" run "$work/shot.json" >"$work/run3.log" 2>&1 &
pid=$!
for _ in $(seq 1 400); do
  [[ -f $work/shot/hdr/probe.0004.exr ]] && break
  sleep 0.02
done
kill -9 -- -"$pid" 2>/dev/null || true
wait "$pid" 2>/dev/null || true
before=$(cd "$work/shot" && find hdr env_nocolor env render -name '*.exr' ! -name '.*' -printf '%p %T@\n' 2>/dev/null | sort || true)
[[ -n $before ]] || fail "the kill came before any frame was written"
"$bin/vbl" run "$work/shot.json" >"$work/run4.log" 2>&1 || { cat "$work/run4.log"; fail "resumed run"; }
for f in $(seq -f %04g 1 12); do
  [[ -f $work/shot/render/comp.$f.exr ]] || fail "render/comp.$f.exr missing after resume"
done
while read -r path mtime; do
  now=$(cd "$work/shot" && find "$path" -printf '%T@\n')
  [[ $now == "$mtime" ]] || fail "$path was rewritten after the resume (done before the kill)"
done <<<"$before"
if find "$work/shot" -name '*.vbl-tmp-*' | grep -q .; then fail "temporary files left behind"; fi

# 4. Bad input: one clear line, nothing run.
cat >"$work/bad_field.json" <<JSON
{"schema": "vbl.shot/1", "folder": "shot", "calibrate": false, "rendr": {}}
JSON
expect_error() {  # expect_error REGEX ARGS...: vbl run fails with one line matching REGEX
  local regex=$1 out
  shift
  out=$("$bin/vbl" run "$@" 2>&1) && fail "vbl run $* succeeded"
  [[ $(wc -l <<<"$out") -eq 1 ]] || fail "more than one line: $out"
  grep -Eq -- "$regex" <<<"$out" || fail "'$out' does not match '$regex'"
}
expect_error "/rendr: unknown field" "$work/bad_field.json"
cat >"$work/bad_folder.json" <<JSON
{"schema": "vbl.shot/1", "folder": "nowhere"}
JSON
expect_error "/folder: .*nowhere: no such folder" "$work/bad_folder.json"
expect_error "from bogus: not a step" "$work/shot.json" --from bogus
# The ball's reflectance is the rig owner's to give: no default stands in for it.
sed 's/"ball_reflectance": 0.7, //' "$work/shot.json" >"$work/no_reflectance.json"
expect_error "/calibrate/ball_reflectance: .*required" "$work/no_reflectance.json"
mv "$work/shot/plate" "$work/plate.away"
expect_error "plate/plate.####.exr: no frames on disk" "$work/shot.json"
mv "$work/plate.away" "$work/shot/plate"
# A failing stage stops the run with its exit code.
cp "$work/shot/calib/probe.json" "$work/probe.json.bak"
echo '{"schema": "vbl.probe/1"}' >"$work/shot/calib/probe.json"
set +e
"$bin/vbl" run "$work/shot.json" --from preprocess --force >"$work/run5.log" 2>&1
rc=$?
set -e
[[ $rc -ne 0 ]] || fail "a failing stage did not fail the run"
grep -q "run: step preprocess (vbl-preprocess) failed with exit code $rc" "$work/run5.log" || { cat "$work/run5.log"; fail "failure not reported"; }
if grep -q "run: color" "$work/run5.log"; then fail "steps after the failure ran"; fi
cp "$work/probe.json.bak" "$work/shot/calib/probe.json"
echo "vbl run: all checks passed"
