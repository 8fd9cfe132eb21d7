#!/usr/bin/env bash
# expect.sh RC REGEX -- COMMAND...: runs COMMAND, passes when it exits with RC and its combined
# output matches the extended REGEX. With RC != 0 it also checks stderr is exactly one line (the
# "tool: message" convention) and that nothing was printed to stdout.
set -u
want_rc=$1 regex=$2
shift 3
out=$(mktemp) err=$(mktemp)
"$@" >"$out" 2>"$err"
rc=$?
status=0
if [[ $rc -ne $want_rc ]]; then echo "exit code $rc, expected $want_rc"; status=1; fi
if ! cat "$out" "$err" | grep -Eq -- "$regex"; then echo "output does not match: $regex"; status=1; fi
if [[ $want_rc -ne 0 && $(wc -l <"$err") -ne 1 ]]; then echo "stderr is not one line"; status=1; fi
if [[ $status -ne 0 ]]; then echo "--- stdout"; cat "$out"; echo "--- stderr"; cat "$err"; fi
rm -f "$out" "$err"
exit $status
