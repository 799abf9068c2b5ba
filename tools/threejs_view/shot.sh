#!/usr/bin/env bash
# tools/threejs_view/shot.sh GLB OUT.png [FRAME] — a three.js view of an mtc motion.glb in
# headless Debian chromium (SwiftShader WebGL), for docs/threejs_screenshot.png. three is pinned
# by package-lock.json (npm ci here); chromium comes from `tools/deps.sh chromium`.
set -euo pipefail
GLB=$(realpath "$1"); OUT=$(realpath -m "$2"); FRAME=${3:-0}
cd "$(dirname "$0")"
bash ../deps.sh chromium
[ -f node_modules/three/package.json ] || npm ci --no-audit --no-fund --loglevel=error
PORT=$((20000 + RANDOM % 20000))
node serve.js . "$PORT" "$GLB" & SP=$!
trap 'kill $SP 2>/dev/null' EXIT
sleep 1
timeout 120 chromium --headless=new --no-sandbox --use-angle=swiftshader --enable-unsafe-swiftshader \
  --window-size=800,600 --virtual-time-budget=15000 --screenshot="$OUT" \
  "http://127.0.0.1:$PORT/page.html?frame=$FRAME" 2>/dev/null
echo "shot.sh: wrote $OUT"
