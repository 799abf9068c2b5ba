#!/usr/bin/env bash
# tools/bench_rss.sh MTC — peak resident memory of `mtc capture` on the first 100 and 300 frames
# of franck.mp4 (360x288, decoded by ffmpeg into Y4M files outside the measurement, --upper-body,
# the demo's settings, tools/capture_demo.sh), from GNU time's "Maximum resident set size".
# Prints one row per run and the 300 - 100 difference; issue 8's target is <= 128 MB and the
# same for both lengths (what grows per frame is only the motion kept for BVH/glTF, ~2.3 KB).
# Also run from a pipe (Y4M on stdin, unknown length) for 300 frames, and at 640x480 and 1920x1080
# with and without stage 3 (rows at the end, SIZE_FRAMES frames each, the default capture: no
# --upper-body), at 1920x1080 with franck at 640x480 in its middle (padded: stage 3's working
# resolution bounds its rasterizers and flow by the person's region, 150000 working px, at every
# frame size, so the three stage-3 rows differ by the frame-sized images and I/O alone), and at
# 640x480 with --max-people 3 (the per-person cost beside the 1-person row).
set -euo pipefail
MTC=${1:-build/mtc}
cd "$(dirname "$0")/.."
FRANCK=$(bash tools/assets.sh file franck.mp4)
T=$(mktemp -d); trap 'rm -rf "$T"' EXIT
for n in 100 300; do
  ffmpeg -loglevel error -nostdin -i "$FRANCK" -frames:v "$n" -f yuv4mpegpipe -pix_fmt yuv420p "$T/f$n.y4m"
done
rss() { grep 'Maximum resident set size' "$1" | grep -o '[0-9]*$'; }
printf '%-34s %8s %10s\n' "run" "frames" "peak RSS"
for n in 100 300; do
  /usr/bin/time -v "$MTC" capture "$T/f$n.y4m" -o "$T/o$n" --upper-body --quiet --max-people 1 2> "$T/t$n" >/dev/null ||
    { cat "$T/t$n"; exit 1; }
  printf '%-34s %8s %7.1f MB\n' "y4m file, --threads 2 (default)" "$n" "$(echo "$(rss "$T/t$n") / 1024" | bc -l)"
done
/usr/bin/time -v sh -c "cat '$T/f300.y4m' | '$MTC' capture - -o '$T/p300' --upper-body --quiet --max-people 1" 2> "$T/tp" >/dev/null
printf '%-34s %8s %7.1f MB\n' "y4m on stdin (unknown length)" 300 "$(echo "$(rss "$T/tp") / 1024" | bc -l)"
a=$(rss "$T/t100"); b=$(rss "$T/t300")
printf '300 - 100 frames: %+.1f MB (target <= 128 MB peak, constant in frames)\n' "$(echo "($b - $a) / 1024" | bc -l)"
# Frame-size rows (issue 19's targets): the first SIZE_FRAMES (default 30) frames of franck.mp4
# scaled by ffmpeg to 640x480 and 1920x1080, default capture (stage 3 on) and --no-track; then
# 640x480 with --max-people 3 (franck has one person: the other slots' nets and arenas are planned
# all the same).
SIZE_FRAMES=${SIZE_FRAMES:-30}
for size in 640x480 1920x1080; do
  ffmpeg -loglevel error -nostdin -i "$FRANCK" -frames:v "$SIZE_FRAMES" -vf "scale=${size/x/:}" -f yuv4mpegpipe \
    -pix_fmt yuv420p "$T/s$size.y4m"
  for mode in track no-track; do
    extra=; [ "$mode" = no-track ] && extra=--no-track
    case "$size/$mode" in 640x480/track) target=64 ;; 1920x1080/track) target=96 ;; 640x480/no-track) target=48 ;; *) target=- ;; esac
    /usr/bin/time -v "$MTC" capture "$T/s$size.y4m" -o "$T/s$size$mode" --quiet --max-people 1 $extra 2> "$T/ts" >/dev/null ||
      { cat "$T/ts"; exit 1; }
    printf '%-34s %8s %7.1f MB  (target %s MB)\n' "$size ${extra:-stage 3 on}" "$SIZE_FRAMES" \
      "$(echo "$(rss "$T/ts") / 1024" | bc -l)" "$target"
    rm -rf "$T/s$size$mode"
  done
done
ffmpeg -loglevel error -nostdin -i "$FRANCK" -frames:v "$SIZE_FRAMES" -vf "scale=640:480,pad=1920:1080:640:300" \
  -f yuv4mpegpipe -pix_fmt yuv420p "$T/pad.y4m"
/usr/bin/time -v "$MTC" capture "$T/pad.y4m" -o "$T/pad" --quiet --max-people 1 2> "$T/ts" >/dev/null ||
  { cat "$T/ts"; exit 1; }
printf '%-34s %8s %7.1f MB  (the person 640x480)\n' "1920x1080 padded, stage 3 on" "$SIZE_FRAMES" \
  "$(echo "$(rss "$T/ts") / 1024" | bc -l)"
rm -rf "$T/pad" "$T/pad.y4m"
/usr/bin/time -v "$MTC" capture "$T/s640x480.y4m" -o "$T/people" --quiet --max-people 3 2> "$T/ts" >/dev/null ||
  { cat "$T/ts"; exit 1; }
printf '%-34s %8s %7.1f MB  (1 person: the 640x480 stage 3 row)\n' "640x480 --max-people 3" "$SIZE_FRAMES" \
  "$(echo "$(rss "$T/ts") / 1024" | bc -l)"
