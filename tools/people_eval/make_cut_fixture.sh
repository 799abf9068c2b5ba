#!/usr/bin/env bash
# tools/people_eval/make_cut_fixture.sh PEOPLE_EVAL — remakes fixtures/people_cut/ (tests/
# test_people_tiles.cpp): frame 10 of `people_eval --scene cross --seed 15 --frames 40` (640x480,
# rendered by tools/people_eval's rasterizer) as JPEG (quality 4 of ffmpeg's 2-31 scale), and its
# truth.txt line per body (the silhouette box of each body alone, px, its joint-extent height and
# visible fraction). Body 1, the walker farther away, at x 359-419, y 164-364: MoveNet misses them on the whole frame
# at 256 px, and every zoomed square of the 640x480 grid that sees them cuts them (their head lies
# on the top edge of the lower row, their feet below the upper row).
set -euo pipefail
PE=${1:?usage: make_cut_fixture.sh path/to/people_eval}
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
W=$(mktemp -d)
trap 'rm -rf "$W"' EXIT
"$PE" --bvh "$(bash "$ROOT/tools/assets.sh" file 01_03.bvh)" --background "$(bash "$ROOT/tools/assets.sh" file building.jpg)" \
  --models "$ROOT/models" --scene cross --seed 15 --frames 40 --write "$W" --no-capture
mkdir -p "$ROOT/fixtures/people_cut"
ffmpeg -loglevel error -nostdin -y -i "$W/frame_0010.png" -q:v 4 "$ROOT/fixtures/people_cut/cross15_0010.jpg"
grep -E "^truth frame_0010" "$W/truth.txt" > "$ROOT/fixtures/people_cut/truth.txt"
ls -la "$ROOT/fixtures/people_cut"
