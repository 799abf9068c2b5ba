#!/usr/bin/env bash
# tools/bench_rss.sh MTC — peak resident memory of `mtc capture` on the first 100 and 300 frames
# of franck.mp4 (360x288, decoded by ffmpeg into Y4M files outside the measurement, --upper-body,
# the demo's settings, tools/capture_demo.sh), from GNU time's "Maximum resident set size".
# Every row is the default capture (--max-people 8, capture/people.h: MoveNet is loaded only once
# a scene may hold a second person), with the same run at --max-people 1 (the one-person path)
# beside it and the difference: what looking for others costs on a clip of one person.
# Prints the 300 - 100 difference; issue 8's target is <= 128 MB and the same for both lengths
# (what grows per frame is only the motion kept for BVH/glTF, ~2.3 KB).
# Also run from a pipe (Y4M on stdin, unknown length) for 300 frames, and at 640x480 and 1920x1080
# with and without stage 3 (rows at the end, SIZE_FRAMES frames each, no --upper-body; issue 19's
# targets apply to the default capture), at 1920x1080 with franck at 640x480 in its middle
# (padded: stage 3's working resolution bounds its rasterizers and flow by the person's region,
# 150000 working px, at every frame size, so the three stage-3 rows differ by the frame-sized
# images and I/O alone), and at 640x480 with --max-people 3 (one person: the 640x480 stage-3 row).
set -euo pipefail
MTC=${1:-build/mtc}
cd "$(dirname "$0")/.."
FRANCK=$(bash tools/assets.sh file franck.mp4)
T=$(mktemp -d); trap 'rm -rf "$T"' EXIT
for n in 100 300; do
  ffmpeg -loglevel error -nostdin -i "$FRANCK" -frames:v "$n" -f yuv4mpegpipe -pix_fmt yuv420p "$T/f$n.y4m"
done
rss() { grep 'Maximum resident set size' "$1" | grep -o '[0-9]*$'; }
mb() { echo "$1 / 1024" | bc -l; }
# peak KB of `mtc capture INPUT -o T/out --quiet ARGS...` (on stdin when INPUT is a pipe's file: stdin:FILE)
peak() {
  local in=$1; shift
  rm -rf "$T/out"
  if [ "${in#stdin:}" != "$in" ]; then
    /usr/bin/time -v sh -c "cat '${in#stdin:}' | '$MTC' capture - -o '$T/out' --quiet $*" 2> "$T/t" >/dev/null ||
      { cat "$T/t" >&2; exit 1; }
  else
    /usr/bin/time -v "$MTC" capture "$in" -o "$T/out" --quiet "$@" 2> "$T/t" >/dev/null || { cat "$T/t" >&2; exit 1; }
  fi
  rm -rf "$T/out"
  rss "$T/t"
}
# row LABEL FRAMES NOTE INPUT ARGS...: the default capture (up to 8 people) and --max-people 1
row() {
  local label=$1 frames=$2 note=$3; shift 3
  local a b
  a=$(peak "$@"); b=$(peak "$@" --max-people 1)
  printf '%-34s %6s %8.1f MB %8.1f MB %+7.1f MB  %s\n' "$label" "$frames" "$(mb "$a")" "$(mb "$b")" \
    "$(mb "$((a - b))")" "$note"
  last_default=$a
}
printf '%-34s %6s %11s %11s %10s\n' "run" "frames" "default" "1 person" "difference"
row "y4m file, --threads 2 (default)" 100 "" "$T/f100.y4m" --upper-body; a=$last_default
row "y4m file, --threads 2 (default)" 300 "" "$T/f300.y4m" --upper-body; b=$last_default
row "y4m on stdin (unknown length)" 300 "" "stdin:$T/f300.y4m" --upper-body
printf '300 - 100 frames (default): %+.1f MB (target <= 128 MB peak, constant in frames)\n' "$(mb "$((b - a))")"
# Frame-size rows (issue 19's targets): the first SIZE_FRAMES (default 30) frames of franck.mp4
# scaled by ffmpeg to 640x480 and 1920x1080, stage 3 on and --no-track.
SIZE_FRAMES=${SIZE_FRAMES:-30}
for size in 640x480 1920x1080; do
  ffmpeg -loglevel error -nostdin -i "$FRANCK" -frames:v "$SIZE_FRAMES" -vf "scale=${size/x/:}" -f yuv4mpegpipe \
    -pix_fmt yuv420p "$T/s$size.y4m"
  for mode in track no-track; do
    extra=; [ "$mode" = no-track ] && extra=--no-track
    case "$size/$mode" in 640x480/track) target=64 ;; 1920x1080/track) target=96 ;; 640x480/no-track) target=48 ;; *) target=- ;; esac
    row "$size ${extra:-stage 3 on}" "$SIZE_FRAMES" "(target $target MB)" "$T/s$size.y4m" $extra
  done
done
ffmpeg -loglevel error -nostdin -i "$FRANCK" -frames:v "$SIZE_FRAMES" -vf "scale=640:480,pad=1920:1080:640:300" \
  -f yuv4mpegpipe -pix_fmt yuv420p "$T/pad.y4m"
row "1920x1080 padded, stage 3 on" "$SIZE_FRAMES" "(the person 640x480)" "$T/pad.y4m"
rm -f "$T/pad.y4m"
p3=$(peak "$T/s640x480.y4m" --max-people 3)
printf '%-34s %6s %8.1f MB %11s %10s  (1 person: the 640x480 stage 3 row)\n' "640x480 --max-people 3" "$SIZE_FRAMES" \
  "$(mb "$p3")" "" ""
