#!/usr/bin/env bash
# tools/e2e/holistic.sh CLIPS_TXT FRAMES_DIR OUT_DIR — MediaPipe Holistic (npm
# @mediapipe/holistic@0.5.1675471629, CPU mode) on the e2e frames in Debian's chromium, driven by
# npm puppeteer-core@24.10.0, served from 127.0.0.1 only; the same page and package setup as
# tools/holistic_peer/run.sh (its scratch folder build/holistic_peer is shared). Writes
# OUT_DIR/<clip>.txt (format: holistic_drive.js).
set -euo pipefail
CLIPS=${1:?usage: holistic.sh CLIPS_TXT FRAMES_DIR OUT_DIR}
FRAMES=${2:?}
OUT=${3:?}
mkdir -p "$OUT"
CLIPS=$(realpath "$CLIPS"); FRAMES=$(realpath "$FRAMES"); OUT=$(realpath "$OUT")
HERE=$(cd "$(dirname "$0")" && pwd)
ROOT=$(cd "$HERE/../.." && pwd)
W=${W:-$ROOT/build/holistic_peer}
PORT=${PORT:-8773}
[ -x /usr/bin/chromium ] || apt-get install -y chromium
mkdir -p "$W" "$OUT"
cd "$W"
[ -f package.json ] || echo '{"name":"mtc-holistic-peer","private":true}' > package.json
[ -d node_modules/puppeteer-core ] && [ -d node_modules/@mediapipe/holistic ] || \
  npm install --no-audit --no-fund --save-exact puppeteer-core@24.10.0 @mediapipe/holistic@0.5.1675471629
if [ ! -f www/holistic/holistic.js ]; then
  mkdir -p www
  cp -rL "$W/node_modules/@mediapipe/holistic" www/holistic && chmod -R u+w www/holistic
  python3 "$ROOT/tools/holistic_peer/graph_outputs.py" "$W/node_modules/@mediapipe/holistic" www/holistic
fi
cp "$ROOT/tools/holistic_peer/page.html" www/page.html
rm -rf www/e2e && mkdir -p www/e2e
while read -r clip _; do
  cp -rL "$FRAMES/$clip" "www/e2e/$clip"
done < "$CLIPS"
node "$ROOT/tools/holistic_peer/serve.js" "$W/www" "$PORT" > "$W/serve_e2e.log" 2>&1 &
SERVER=$!
trap 'kill $SERVER 2>/dev/null || true' EXIT
for _ in $(seq 50); do curl -sf "http://127.0.0.1:$PORT/page.html" >/dev/null && break; sleep 0.2; done
NODE_PATH="$W/node_modules" node "$HERE/holistic_drive.js" "http://127.0.0.1:$PORT/" "$CLIPS" "$OUT" "$W/www"
