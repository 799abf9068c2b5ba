#!/usr/bin/env bash
# tools/arm_capture_check.sh ARM_MTC HOST_MTC [FRAMES] — the cross-ISA capture check of docs/arm.md:
# the first FRAMES (default 10) frames of franck.mp4 at 640x480 (ffmpeg, Y4M), `mtc capture
# --upper-body --threads 1` by the host (x86-64) build and by the ARM build under qemu-user
# ($QEMU, default qemu-aarch64-static), then every joint of every frame compared:
#   3D position x, y, z (metres, camera frame): max |ARM - host| <= TOL_M (default 0.01 m)
#   image position u, v (pixels of the input frame): max |ARM - host| <= TOL_PX (default 2 px)
# The bytes differ across ISAs (fused vs separate multiply-add, NEON vs AVX2 summation order,
# ARMv7's flush-to-zero), so the check is a tolerance, not identity; the tolerances are an order
# of magnitude below the pipeline's own error (docs/arm.md). Prints both maxima and the frames
# compared; exit 1 when a tolerance is exceeded or a run fails.
set -euo pipefail
ARM_MTC=$1; HOST_MTC=$2; N=${3:-10}
QEMU=${QEMU:-qemu-aarch64-static}; TOL_M=${TOL_M:-0.01}; TOL_PX=${TOL_PX:-2}
cd "$(dirname "$0")/.."
MODELS=${MTC_MODELS:-models}
FRANCK=$(bash tools/assets.sh file franck.mp4)
T=$(mktemp -d); trap 'rm -rf "$T"' EXIT
ffmpeg -loglevel error -nostdin -i "$FRANCK" -frames:v "$N" -vf scale=640:480 -f yuv4mpegpipe -pix_fmt yuv420p "$T/in.y4m"
"$HOST_MTC" capture "$T/in.y4m" -o "$T/host" --upper-body --quiet --threads 1 --models "$MODELS" > "$T/host.log" 2>&1 ||
  { cat "$T/host.log"; echo "arm_capture_check: host capture failed" >&2; exit 1; }
t0=$SECONDS
"$QEMU" "$ARM_MTC" capture "$T/in.y4m" -o "$T/arm" --upper-body --quiet --threads 1 --models "$MODELS" > "$T/arm.log" 2>&1 ||
  { cat "$T/arm.log"; echo "arm_capture_check: ARM capture under $QEMU failed" >&2; exit 1; }
echo "arm_capture_check: $N frames under $QEMU in $((SECONDS - t0)) s"
if cmp -s "$T/host/joints.csv" "$T/arm/joints.csv"; then same="identical bytes"; else same="bytes differ"; fi
awk -F, -v tol_m="$TOL_M" -v tol_px="$TOL_PX" -v same="$same" '
  FNR == 1 { next }
  NR == FNR { key = $1 "," $3; for (i = 5; i <= 9; ++i) h[key, i] = $i; nh++; next }
  { key = $1 "," $3; if (!((key, 5) in h)) { missing++; next }
    for (i = 5; i <= 9; ++i) { d = $i - h[key, i]; if (d < 0) d = -d
      if (i <= 7) { if (d > dm) dm = d } else { if (d > dp) dp = d } }
    frames[$1] = 1; na++ }
  END {
    nf = 0; for (f in frames) nf++
    printf "arm_capture_check: %d frames, %d joint rows (host %d): max |d xyz| = %.6f m (tol %s), max |d uv| = %.4f px (tol %s), %s\n", nf, na, nh, dm, tol_m, dp, tol_px, same
    if (na == 0 || na != nh || missing > 0) { print "arm_capture_check: joint rows differ in number"; exit 1 }
    if (dm > tol_m || dp > tol_px) { print "arm_capture_check: FAILED (tolerance exceeded)"; exit 1 }
  }' "$T/host/joints.csv" "$T/arm/joints.csv"
