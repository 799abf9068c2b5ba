#!/usr/bin/env bash
# tools/people_eval/make_split_fixture.sh PEOPLE_EVAL — remakes fixtures/people_split/ (tests/
# test_people_split.cpp): frames 0-4 of `people_eval --scene three --seed 13 --frames 40` (640x480, rendered
# by tools/people_eval's rasterizer: a walker in front of a standing body that it hides 27-87 %
# of, a second walker apart), as JPEG (quality 4 of ffmpeg's 2-31 scale), and its truth.txt (the
# silhouette box of each body alone, px, and its visible fraction, per frame).
set -euo pipefail
PE=${1:?usage: make_split_fixture.sh path/to/people_eval}
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
W=$(mktemp -d)
trap 'rm -rf "$W"' EXIT
"$PE" --bvh "$(bash "$ROOT/tools/assets.sh" file 01_03.bvh)" --background "$(bash "$ROOT/tools/assets.sh" file building.jpg)" \
  --models "$ROOT/models" --scene three --seed 13 --frames 40 --write "$W" --no-capture
mkdir -p "$ROOT/fixtures/people_split"
for f in 0 1 2 3 4; do
  ffmpeg -loglevel error -nostdin -y -i "$W/frame_000$f.png" -q:v 4 "$ROOT/fixtures/people_split/frame_000$f.jpg"
done
grep -E "^truth frame_000[0-4]" "$W/truth.txt" > "$ROOT/fixtures/people_split/truth.txt"
ls -la "$ROOT/fixtures/people_split"
