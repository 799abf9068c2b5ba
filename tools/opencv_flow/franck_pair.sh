#!/usr/bin/env bash
# tools/opencv_flow/franck_pair.sh DIR — writes DIR/f_1.pgm and DIR/f_2.pgm: frames 60 and 61 of
# franck.mp4 (fetched and checksummed by tools/assets.sh), decoded to grey by ffmpeg. The frame
# pair of the flow goldens (make_golden.sh) and bench-flow (bench.sh); tests/test_flow.cpp decodes
# the same pair itself.
set -euo pipefail
dir=$1
video=$(bash "$(dirname "$0")/../assets.sh" file franck.mp4)
ffmpeg -v error -y -i "$video" -vf 'select=between(n\,60\,61)' -vsync 0 -frames:v 2 -pix_fmt gray "$dir/f_%d.pgm"
