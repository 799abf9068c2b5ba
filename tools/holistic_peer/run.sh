#!/usr/bin/env bash
# tools/holistic_peer/run.sh — reference landmarks from MediaPipe Holistic itself, run as its users
# run it: npm @mediapipe/holistic@0.5.1675471629 in Debian's chromium (headless), driven by npm
# puppeteer-core@24.10.0 (the last release for Node 20), served from 127.0.0.1 only, CPU mode
# (useCpuInference:true). Writes fixtures/holistic/{messi5,astronaut,grace_hopper,noperson}.txt and
# franck_seq.txt (first SEQ_N=100 frames of franck.mp4). Format: see drive.js's header.
# Scratch folder: ${W:-build/holistic_peer} (npm installs, web root, frames). Rerun any time.
# Notes: the JS API has no static-image flag, so stills reset() the graph before send(); world
# landmarks appear as results.za in the minified build; WebGL needs --use-angle=swiftshader even
# though CPU inference is used (the page still creates a GL context for image input).
# Repeatability: the public Holistic.send() stamps frames with performance.now(), so its one-euro
# filter on the body ROI followed the machine's load (earlier runs of franck differed by 1.0% of the
# box height); page.html gives the graph the frame times instead (see there), and stills and video
# come out the same run to run. Timings depend on the machine's load (recorded in the fixtures).
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
ROOT=$(cd "$HERE/../.." && pwd)
W=${W:-$ROOT/build/holistic_peer}
OUT=${OUT:-$ROOT/fixtures/holistic}
PORT=${PORT:-8771}
SEQ_N=${SEQ_N:-100}
export SEQ_N
mkdir -p "$W"
[ -x /usr/bin/chromium ] || apt-get install -y chromium
command -v ffmpeg >/dev/null || apt-get install -y ffmpeg
cd "$W"
[ -f package.json ] || echo '{"name":"mtc-holistic-peer","private":true}' > package.json
[ -d node_modules/puppeteer-core ] && [ -d node_modules/@mediapipe/holistic ] || \
  npm install --no-audit --no-fund --save-exact puppeteer-core@24.10.0 @mediapipe/holistic@0.5.1675471629
rm -rf www && mkdir -p www/img www/franck
# the package as served: a copy whose graph also reports the person detection and the next
# frame's body ROI (graph_outputs.py; observers only, the landmarks are unchanged)
cp -rL "$W/node_modules/@mediapipe/holistic" www/holistic && chmod -R u+w www/holistic
python3 "$HERE/graph_outputs.py" "$W/node_modules/@mediapipe/holistic" www/holistic
cp "$HERE/page.html" www/page.html
for f in messi5.jpg astronaut.png grace_hopper.jpg; do cp "$("$ROOT/tools/assets.sh" file "$f")" www/img/; done
# a frame with nobody in it: a smooth synthetic gradient, made by ffmpeg once (negative case; the
# gradients source is not repeatable run to run although seeded, so an existing frame is kept)
NOPERSON="$ROOT/fixtures/holistic/noperson.png"
[ -f "$NOPERSON" ] || ffmpeg -v error -y -f lavfi -i "gradients=s=320x240:seed=7" -frames:v 1 "$NOPERSON"
cp "$NOPERSON" www/img/noperson.png
[ "$OUT/noperson.png" -ef "$NOPERSON" ] || cp "$NOPERSON" "$OUT/noperson.png"  # for our own negative test
ffmpeg -v error -y -i "$("$ROOT/tools/assets.sh" file franck.mp4)" -frames:v "$SEQ_N" -start_number 1 www/franck/frame_%04d.png
node "$HERE/serve.js" "$W/www" "$PORT" > serve.log 2>&1 &
SERVER=$!
trap 'kill $SERVER 2>/dev/null || true' EXIT
for _ in $(seq 50); do curl -sf "http://127.0.0.1:$PORT/page.html" >/dev/null && break; sleep 0.2; done
NODE_PATH="$W/node_modules" node "$HERE/drive.js" "http://127.0.0.1:$PORT/" "$OUT"
