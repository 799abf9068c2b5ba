#!/usr/bin/env bash
# tools/valgrind_capture.sh [MTC] [FRAMES] — Valgrind memcheck over one short end-to-end capture:
# the first FRAMES (default 3) frames of franck.mp4 as Y4M, --upper-body --overlay (every stage
# and every writer: params.jsonl, joints.csv, BVH, GLB, PNG, MJPEG AVI), 2 threads.
# MTC_SIMD=avx2: Valgrind does not emulate AVX-512, so the AVX2 kernels run (the same code the
# ASan suite checks on this machine at AVX-512). Exit status 1 on any memcheck error; prints the
# ERROR SUMMARY and the leak summary. Slow: about a minute per frame.
set -euo pipefail
MTC=${1:-build/mtc}; N=${2:-3}
cd "$(dirname "$0")/.."
command -v valgrind >/dev/null || { echo "valgrind_capture.sh: install valgrind (apt-get install valgrind)" >&2; exit 2; }
FRANCK=$(bash tools/assets.sh file franck.mp4)
T=$(mktemp -d); trap 'rm -rf "$T"' EXIT
ffmpeg -loglevel error -nostdin -i "$FRANCK" -frames:v "$N" -f yuv4mpegpipe -pix_fmt yuv420p "$T/in.y4m"
set +e
MTC_SIMD=avx2 valgrind --tool=memcheck --error-exitcode=1 --leak-check=full --show-leak-kinds=definite,indirect \
  --errors-for-leak-kinds=definite,indirect --track-origins=yes --log-file="$T/vg.log" \
  "$MTC" capture "$T/in.y4m" -o "$T/out" --upper-body --overlay --threads 2 --quiet --max-people 1
rc=$?
set -e
grep -E "ERROR SUMMARY|definitely lost|indirectly lost|possibly lost|still reachable|All heap blocks" "$T/vg.log" | sed 's/^==[0-9]*== //'
[ "$rc" -eq 0 ] || { echo "--- memcheck log:"; grep -v "^==[0-9]*== *$" "$T/vg.log" | head -80; }
lines=$(wc -l < "$T/out/params.jsonl" 2>/dev/null || echo 0)
echo "valgrind_capture.sh: exit $rc, $lines params.jsonl lines for $N frames"
exit "$rc"
