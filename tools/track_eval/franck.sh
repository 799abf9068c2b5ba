#!/usr/bin/env bash
# tools/track_eval/franck.sh MTC TRACK_EVAL OUT [FRAMES] — stage 3 on real video (make eval-track-video):
# the first FRAMES (300) frames of franck.mp4 (decoded by ffmpeg to Y4M, as tools/capture_demo.sh
# does), mtc capture --upper-body with tracking (default, with --overlay: OUT/track/overlay/*.png
# and OUT/track/overlay.avi for a person to look at) and with --no-track, then track_eval video
# compares the mean joint acceleration of the two joints.csv files. TRACK_ARGS (environment) adds
# options to the tracked run, e.g. TRACK_ARGS="--track fast".
set -euo pipefail
MTC=${1:-build/mtc}; EVAL=${2:-build/track_eval}; OUT=${3:-build/track_video}; FRAMES=${4:-300}
cd "$(dirname "$0")/../.."
command -v ffmpeg >/dev/null || { echo "franck.sh: ffmpeg missing (run tools/deps.sh)" >&2; exit 1; }
FRANCK=$(bash tools/assets.sh file franck.mp4)
mkdir -p "$OUT"
Y4M="$OUT/franck_$FRAMES.y4m"
[ -s "$Y4M" ] || ffmpeg -loglevel error -nostdin -y -i "$FRANCK" -frames:v "$FRAMES" -f yuv4mpegpipe -pix_fmt yuv420p "$Y4M"
rm -rf "$OUT/track" "$OUT/notrack"
echo "== mtc capture (tracking) -> $OUT/track"
"$MTC" capture "$Y4M" -o "$OUT/track" --upper-body --overlay --quiet --max-people 1 ${TRACK_ARGS:-}
echo "== mtc capture --no-track -> $OUT/notrack"
"$MTC" capture "$Y4M" -o "$OUT/notrack" --upper-body --no-track --quiet --max-people 1
size=$(ffprobe -v error -select_streams v:0 -show_entries stream=width,height -of csv=s=x:p=0 "$FRANCK")
"$EVAL" video "$OUT/track/joints.csv" "$OUT/notrack/joints.csv" --size "$size"
echo "overlays of the tracked run: $OUT/track/overlay/ (PNG per frame), $OUT/track/overlay.avi"
