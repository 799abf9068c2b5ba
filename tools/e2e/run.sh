#!/usr/bin/env bash
# tools/e2e/run.sh E2E OUT — make eval-e2e: scenes (e2e gen), Blender renders cached by checksum,
# MediaPipe Holistic on the frames (tools/e2e/holistic.sh), the four systems scored (e2e score).
#   FULL=1           also the full set (40 clips x 40 frames)
#   TUNE=1           also 6 more tuning clips (gen.h tuning_extra_clips), for choosing settings
#   BVH=FILE         clips of any CMU-named BVH instead (the held-out conditions)
#   E2E_HOLISTIC=0   skip the Holistic peer
#   E2E_SAMPLES=N    Cycles samples per pixel (default 12; part of the cache key)
#   E2E_GRAVITY=1    mtc is also given the camera's pitch (e2e score --known-gravity)
#   E2E_BODY_NET=NET mtc's body net (e2e score --body-net: lite | full | heavy; default full)
#   E2E_RENDER_ONLY=1  stop after the renders
# Cache: ${MTC_CACHE:-~/.cache/mtc}/e2e/<sha256 of mesh.bin, verts.bin, scene.json, render.py, the
# background photo and the sample count>/frame_NNNN.jpg — the same scene never renders twice.
set -euo pipefail
E2E=${1:?usage: run.sh path/to/e2e OUT_DIR}
OUT=${2:?usage: run.sh path/to/e2e OUT_DIR}
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
CACHE=${MTC_CACHE:-$HOME/.cache/mtc}/e2e
SAMPLES=${E2E_SAMPLES:-12}
command -v blender >/dev/null || bash "$ROOT/tools/deps.sh" blender
mkdir -p "$OUT" "$CACHE"
BVH_DIR=$(dirname "$(bash "$ROOT/tools/assets.sh" file 01_01.bvh)")
bash "$ROOT/tools/assets.sh" file 01_03.bvh >/dev/null
GEN_ARGS=(--out "$OUT/scenes" --bvh-dir "$BVH_DIR" --models "$ROOT/models")
[ "${FULL:-0}" = 1 ] && GEN_ARGS+=(--full)
[ "${TUNE:-0}" = 1 ] && GEN_ARGS+=(--tuning-extra)
[ -n "${BVH:-}" ] && GEN_ARGS+=(--bvh "$BVH")
rm -rf "$OUT/scenes" && mkdir -p "$OUT/scenes" "$OUT/frames"
"$E2E" gen "${GEN_ARGS[@]}"
t0=$(date +%s)
while read -r clip _; do
  S="$OUT/scenes/$clip"
  bg=$(sed -n 's/.*"background": "\([^"]*\)".*/\1/p' "$S/scene.json")
  bgp=$(bash "$ROOT/tools/assets.sh" file "$bg")
  key=$( { sha256sum "$OUT/scenes/mesh.bin" "$S/verts.bin" "$S/scene.json" "$ROOT/tools/e2e/render.py" "$bgp" | cut -d' ' -f1; echo "samples $SAMPLES"; } | sha256sum | cut -d' ' -f1)
  n=$(sed -n 's/.*"frames": \([0-9]*\).*/\1/p' "$S/scene.json")
  if [ ! -f "$CACHE/$key/done" ]; then
    echo "e2e: rendering $clip ($n frames, $SAMPLES samples) -> $CACHE/$key" >&2
    tmp="$CACHE/.tmp.$key.$$"
    rm -rf "$tmp"
    blender -b --factory-startup --python "$ROOT/tools/e2e/render.py" -- "$OUT/scenes/mesh.bin" "$S" "$bgp" "$tmp" "$SAMPLES" \
      > "$OUT/render_$clip.log" 2>&1 || { tail -20 "$OUT/render_$clip.log" >&2; echo "e2e: Blender failed on $clip (log: $OUT/render_$clip.log)" >&2; exit 1; }
    [ "$(ls "$tmp"/frame_*.jpg | wc -l)" = "$n" ] || { echo "e2e: $clip: Blender wrote fewer than $n frames" >&2; exit 1; }
    touch "$tmp/done"
    rm -rf "$CACHE/$key" && mv "$tmp" "$CACHE/$key"
  fi
  ln -sfn "$CACHE/$key" "$OUT/frames/$clip"
done < "$OUT/scenes/clips.txt"
echo "e2e: frames ready in $(( $(date +%s) - t0 )) s" >&2
[ "${E2E_RENDER_ONLY:-0}" = 1 ] && exit 0
SCORE_ARGS=(--data "$OUT/scenes" --frames "$OUT/frames" --models "$ROOT/models" --json "$OUT/e2e.json" --per-frame)
[ "${E2E_GRAVITY:-0}" = 1 ] && SCORE_ARGS+=(--known-gravity)
[ -n "${E2E_BODY_NET:-}" ] && SCORE_ARGS+=(--body-net "$E2E_BODY_NET")
if [ "${E2E_HOLISTIC:-1}" != 0 ]; then
  bash "$ROOT/tools/e2e/holistic.sh" "$OUT/scenes/clips.txt" "$OUT/frames" "$OUT/holistic"
  SCORE_ARGS+=(--holistic "$OUT/holistic")
fi
"$E2E" score "${SCORE_ARGS[@]}" | tee "$OUT/e2e.txt"
