#!/usr/bin/env bash
# tools/anim/expression_curves.sh — the ARKit eyeBlinkLeft/Right and jawOpen weights of a face
# video over time, as a PNG (README "ARKit-style expressions", docs/expression_curves.png):
#   bash tools/anim/expression_curves.sh [MTC] [FRAMES] [OUT.png]   (defaults: build/mtc, 400,
#   docs/expression_curves.png)
# Runs `mtc capture` (default world-frame output: σ fitted in [0, 1]) on the first FRAMES
# frames of franck.mp4 (tools/assets.sh) with --upper-body, reads params.jsonl's σ and maps it
# as capture/arkit.h does (these three weights are clamp(σ_k, 0, 1) of eye_close_l/r and
# jaw_open; the order of σ is the model's expr_names from `mtc model-info`), and plots them
# with gnuplot (tools/deps.sh plot). Also prints the weights' range and how often each is > 0.1.
set -euo pipefail
MTC=${1:-build/mtc}; N=${2:-400}; OUT=${3:-docs/expression_curves.png}
bash "$(dirname "$0")/../deps.sh" plot
MP4=$(bash "$(dirname "$0")/../assets.sh" file franck.mp4)
T=$(mktemp -d); trap 'rm -rf "$T"' EXIT
ffmpeg -loglevel error -nostdin -i "$MP4" -frames:v "$N" -f yuv4mpegpipe -pix_fmt yuv420p - |
  "$MTC" capture - -o "$T/o" --upper-body --quiet --max-people 1
NAMES=$("$MTC" model-info --model "${MTC_MODELS:-models}/body.mtcmodel" | sed -n 's/^expr_names=//p')
python3 - "$T/o/params.jsonl" "$NAMES" > "$T/w.dat" <<'PY'
import json, sys
names = sys.argv[2].split(",")
cols = [names.index(n) for n in ("eye_close_l", "eye_close_r", "jaw_open")]
rows = []
for line in open(sys.argv[1]):
    p = json.loads(line)
    if not p["person"]:
        continue
    w = [min(1.0, max(0.0, p["sigma"][c])) for c in cols]
    rows.append(w)
    print(p["time"], *w)
for k, n in enumerate(("eyeBlinkLeft", "eyeBlinkRight", "jawOpen")):
    v = [r[k] for r in rows]
    print("# %s min %.3f max %.3f frames>0.1 %d of %d" % (n, min(v), max(v), sum(x > 0.1 for x in v), len(v)),
          file=sys.stderr)
PY
gnuplot <<GP
set terminal pngcairo size 1000,420 font "sans,10" noenhanced
set output "$OUT"
set title "ARKit weights from the fitted sigma, franck.mp4 first $N frames (mtc capture --upper-body)"
set xlabel "time (s)"; set ylabel "weight"; set yrange [-0.02:1.02]; set grid
set key top right
plot "$T/w.dat" using 1:2 with lines lw 1.5 title "eyeBlinkLeft", \
     "" using 1:3 with lines lw 1.5 title "eyeBlinkRight", \
     "" using 1:4 with lines lw 1.5 title "jawOpen"
GP
echo "expression_curves.sh: wrote $OUT"
