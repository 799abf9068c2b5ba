#!/usr/bin/env bash
# tools/people_eval/make_small_fixture.sh — remakes fixtures/people_small/vtest_0010.jpg (tests/
# test_people_tiles.cpp): frame 10 of vtest.avi (Debian opencv-doc; tools/assets.sh) scaled to
# 640x480 as the street scripts scale it (tools/people_eval/bench_people.sh), as JPEG (quality 3 of
# ffmpeg's 2-31 scale). It holds a pedestrian about 65 px tall at x 387-416, y 139-204 whom
# MoveNet misses on the whole frame at 256 px and finds in the zoomed square (160, 0, 320).
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
V=$(bash "$ROOT/tools/assets.sh" file vtest.avi)
mkdir -p "$ROOT/fixtures/people_small"
ffmpeg -loglevel error -nostdin -y -i "$V" -vf "select=eq(n\,10),scale=640:480,format=yuv420p" -vsync 0 -frames:v 1 \
  -q:v 3 "$ROOT/fixtures/people_small/vtest_0010.jpg"
ls -la "$ROOT/fixtures/people_small"
