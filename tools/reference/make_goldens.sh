#!/usr/bin/env bash
# Regenerates fixtures/golden/<net>__<image>.txt: TensorFlow.js 4.22.0 (wasm backend, 1 thread)
# outputs of each TFJS model on the exact input tensor mtc feeds its own engine.
#   1. `mtc nn-run NET IMAGE --dump-input X.f32` applies the preprocessing rule of
#      src/nn/preprocess.h (centre square crop, bilinear resize, [0,1] or [-1,1]) and writes the
#      float32 tensor;
#   2. run_tfjs.js runs the original model.json/.bin (not our converted file) on that tensor.
# The test (tests/test_nn.cpp) recomputes the input in C++, checks it against the golden's input
# checksum, runs the .mtcnet and compares outputs. Run from the repo root: `make nn-goldens`.
# Needs: build/mtc, models/*.mtcnet (make models), node 20, and tools/reference/node_modules
# (cd tools/reference && npm ci or npm install: @tensorflow/tfjs@4.22.0, tfjs-backend-wasm@4.22.0).
set -euo pipefail
cd "$(dirname "$0")/../.."
MTC=${MTC:-build/mtc}
TFJS_DIR=$(bash tools/assets.sh models-dir)
[ -d tools/reference/node_modules/@tensorflow/tfjs ] || (cd tools/reference && npm install --no-audit --no-fund)
NETS=${NETS-blazepose-detector blazepose-lite blazepose-full blazepose-heavy handlandmark-lite handlandmark-full handdetect facemesh}
# MoveNet MultiPose (models/movenet-multipose.mtcnet holds its six heads, mk/people.mk): the heads
# into movenet-multipose__<image>.txt and the whole graph's decoded output [1,6,56] into
# movenet-multipose-output__<image>.txt (tests/test_nn.cpp compares measure::movenet_decode to it).
MOVENET=${MOVENET-movenet-multipose}
MOVENET_HEADS=StatefulPartitionedCall/Sigmoid,StatefulPartitionedCall/Sigmoid_1,StatefulPartitionedCall/kpt_regress_0/conv2d_8/BiasAdd,StatefulPartitionedCall/kpt_offset_0/conv2d_9/BiasAdd,StatefulPartitionedCall/box_scale_0/conv2d_5/BiasAdd,StatefulPartitionedCall/box_offset_0/conv2d_6/BiasAdd
declare -A IMG
IMG[astronaut.png]=fixtures/images/astronaut.png
IMG[grace_hopper.jpg]=fixtures/images/grace_hopper.jpg
IMG[sky.png]=fixtures/images/sky.png
IMG[messi5.jpg]=$(bash tools/assets.sh file messi5.jpg)
IMG[handSrc.jpg]=$(bash tools/assets.sh file handSrc.jpg)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
mkdir -p fixtures/golden
for net in $NETS; do
  for img in astronaut.png grace_hopper.jpg messi5.jpg handSrc.jpg sky.png; do
    "$MTC" nn-run "models/$net.mtcnet" "${IMG[$img]}" --dump-input "$tmp/in.f32" > /dev/null
    node tools/reference/run_tfjs.js "$TFJS_DIR" "$net" "$tmp/in.f32" "$img" "fixtures/golden/${net}__${img%.*}.txt"
  done
done
for net in $MOVENET; do
  for img in astronaut.png grace_hopper.jpg messi5.jpg handSrc.jpg sky.png; do
    "$MTC" nn-run "models/$net.mtcnet" "${IMG[$img]}" --dump-input "$tmp/in.f32" > /dev/null
    node tools/reference/run_tfjs.js "$TFJS_DIR" "$net" "$tmp/in.f32" "$img" "fixtures/golden/${net}__${img%.*}.txt" "$MOVENET_HEADS"
    node tools/reference/run_tfjs.js "$TFJS_DIR" "$net" "$tmp/in.f32" "$img" "fixtures/golden/${net}-output__${img%.*}.txt"
  done
done
