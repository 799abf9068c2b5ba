#!/usr/bin/env bash
# tools/capture_demo.sh MTC OUT FRAMES — the `make demo` steps of mk/capture.mk: `mtc capture`
# on a real photo (messi5.jpg) and on the first FRAMES frames of the real video franck.mp4
# (decoded by ffmpeg into a Y4M pipe, --upper-body), with overlays, BVH and glTF, into OUT/.
set -euo pipefail
MTC=${1:-build/mtc}; OUT=${2:-demo_out}; FRAMES=${3:-300}
cd "$(dirname "$0")/.."
command -v ffmpeg >/dev/null || { echo "capture_demo: ffmpeg missing (run tools/deps.sh)" >&2; exit 1; }
MESSI=$(bash tools/assets.sh file messi5.jpg)
FRANCK=$(bash tools/assets.sh file franck.mp4)
rm -rf "$OUT/messi5" "$OUT/franck"
mkdir -p "$OUT"
echo "== mtc capture messi5.jpg -> $OUT/messi5"
"$MTC" capture "$MESSI" -o "$OUT/messi5" --overlay --obj --max-people 1
echo "== ffmpeg franck.mp4 (first $FRAMES frames) | mtc capture - --upper-body -> $OUT/franck"
ffmpeg -loglevel error -nostdin -i "$FRANCK" -frames:v "$FRAMES" -f yuv4mpegpipe -pix_fmt yuv420p - |
  "$MTC" capture - -o "$OUT/franck" --upper-body --overlay --max-people 1
echo
echo "demo outputs:"
for d in messi5 franck; do
  echo "  $OUT/$d/overlay/        per-frame overlays (PNG)"
  echo "  $OUT/$d/overlay.avi     the overlays as MJPEG video"
  echo "  $OUT/$d/motion.bvh      skeleton + motion (Blender: File > Import > BVH)"
  echo "  $OUT/$d/motion.glb      skinned body mesh + skeleton + expression morph targets + animation (glTF 2.0)"
  echo "  $OUT/$d/params.jsonl    per-frame parameters (schema in README)"
done
