#!/usr/bin/env bash
# `make bench-flow`: mtc's Farneback vs OpenCV 4.6's on two consecutive franck.mp4 frames
# upscaled to 640x480 (cv::resize, bilinear), both single-threaded, interleaved in one run,
# best of 10, box and Gaussian windows; then the stage-3 image chain (rasterize, T, R, flow both
# ways on the ROI) on 2 threads. The machine is shared: numbers are indicative.
set -euo pipefail
tool=${1:-build/opencv_flow}
cd "$(dirname "$0")/../.."
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
bash tools/opencv_flow/franck_pair.sh "$tmp"
"$tool" bench "$tmp/f_1.pgm" "$tmp/f_2.pgm" 640 480 10
"$tool" bench "$tmp/f_1.pgm" "$tmp/f_2.pgm" 640 480 10 --gaussian
"$tool" chain "$tmp/f_1.pgm" "$tmp/f_2.pgm" 2 10
