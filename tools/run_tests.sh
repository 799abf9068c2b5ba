#!/usr/bin/env bash
# Runs the doctest binary and closes with the plain summary line "tests: N passed, N failed"
# (doctest's own summary is not a format CI reads). Exit status is the binary's.
set -uo pipefail
bin=$1; shift
out=$(mktemp)
"$bin" "$@" 2>&1 | tee "$out"
rc=${PIPESTATUS[0]}
line=$(grep -E '^\[doctest\] test cases:' "$out" | tail -1)
passed=$(sed -E 's/.*\| *([0-9]+) passed.*/\1/' <<<"$line")
failed=$(sed -E 's/.*\| *([0-9]+) failed.*/\1/' <<<"$line")
skipped=$(sed -E 's/.*\| *([0-9]+) skipped.*/\1/' <<<"$line")
rm -f "$out"
echo "tests: ${passed:-0} passed, ${failed:-0} failed, ${skipped:-0} skipped"
[ -n "$line" ] || { echo "run_tests.sh: $bin printed no doctest summary (crashed?)" >&2; [ "$rc" -ne 0 ] || rc=1; }
exit "$rc"
