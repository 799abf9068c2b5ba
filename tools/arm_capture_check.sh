#!/usr/bin/env bash
# tools/arm_capture_check.sh ARM_MTC HOST_MTC [FRAMES] — the cross-ISA capture check of docs/arm.md:
# the first FRAMES (default 10) frames of franck.mp4 at 640x480 (ffmpeg, Y4M), `mtc capture
# --upper-body --threads 1` by the host (x86-64) build and by the ARM build under qemu-user
# ($QEMU, default qemu-aarch64-static), then every joint of every frame compared:
#   3D position x, y, z (metres, camera frame): max |ARM - host| <= TOL_M (default 0.02 m)
#   image position u, v (pixels of the input frame): max |ARM - host| <= TOL_PX (default 30 px),
#     over the joints the host build projects inside the 640x480 frame: a joint outside it (on
#     franck, fingers below the frame a few cm in front of the camera plane, projected thousands
#     of px away) turns a sub-mm 3D difference into tens of px; its 3D position is still checked.
# The bytes differ across ISAs (fused vs separate multiply-add in scalar code, NEON vs AVX
# kernels, ARMv7's flush-to-zero), so the check is a tolerance, not identity. For scale the host
# build is also run with MTC_SIMD=scalar and its own scalar-vs-SIMD difference printed: the
# tolerances are twice what that difference was when they were set (10 mm, 14 px; docs/arm.md).
# Exit 1 when a tolerance is exceeded or a run fails.
set -euo pipefail
ARM_MTC=$1; HOST_MTC=$2; N=${3:-10}
QEMU=${QEMU:-qemu-aarch64-static}; TOL_M=${TOL_M:-0.02}; TOL_PX=${TOL_PX:-30}
cd "$(dirname "$0")/.."
MODELS=${MTC_MODELS:-models}
FRANCK=$(bash tools/assets.sh file franck.mp4)
T=$(mktemp -d); trap 'rm -rf "$T"' EXIT
ffmpeg -loglevel error -nostdin -i "$FRANCK" -frames:v "$N" -vf scale=640:480 -f yuv4mpegpipe -pix_fmt yuv420p "$T/in.y4m"
"$HOST_MTC" capture "$T/in.y4m" -o "$T/host" --upper-body --quiet --threads 1 --max-people 1 --models "$MODELS" > "$T/host.log" 2>&1 ||
  { cat "$T/host.log"; echo "arm_capture_check: host capture failed" >&2; exit 1; }
MTC_SIMD=scalar "$HOST_MTC" capture "$T/in.y4m" -o "$T/host_scalar" --upper-body --quiet --threads 1 --max-people 1 --models "$MODELS" \
  > "$T/host_scalar.log" 2>&1 || { cat "$T/host_scalar.log"; echo "arm_capture_check: host scalar capture failed" >&2; exit 1; }
t0=$SECONDS
"$QEMU" "$ARM_MTC" capture "$T/in.y4m" -o "$T/arm" --upper-body --quiet --threads 1 --max-people 1 --models "$MODELS" > "$T/arm.log" 2>&1 ||
  { cat "$T/arm.log"; echo "arm_capture_check: ARM capture under $QEMU failed" >&2; exit 1; }
echo "arm_capture_check: $N frames under $QEMU in $((SECONDS - t0)) s"
# max |a - b| over every joint of every frame: "xyz_m uv_px rows_a rows_b missing"
maxdiff() {
  awk -F, 'FNR == 1 { next }
    NR == FNR { for (i = 5; i <= 9; ++i) h[$1 "," $3, i] = $i; nh++; next }
    { key = $1 "," $3; if (!((key, 5) in h)) { missing++; next }
      inside = h[key, 8] >= 0 && h[key, 8] < 640 && h[key, 9] >= 0 && h[key, 9] < 480
      for (i = 5; i <= 9; ++i) { d = $i - h[key, i]; if (d < 0) d = -d
        if (i <= 7) { if (d > dm) dm = d } else if (inside) { if (d > dp) dp = d } }
      na++ }
    END { printf "%.6f %.4f %d %d %d\n", dm, dp, na, nh, missing }' "$1" "$2"
}
read -r sm sp _ _ _ < <(maxdiff "$T/host/joints.csv" "$T/host_scalar/joints.csv")
echo "arm_capture_check: host scalar vs host SIMD (for scale): max |d xyz| = $sm m, max |d uv| in the frame = $sp px"
if cmp -s "$T/host/joints.csv" "$T/arm/joints.csv"; then same="identical bytes"; else same="bytes differ"; fi
read -r dm dp na nh missing < <(maxdiff "$T/host/joints.csv" "$T/arm/joints.csv")
echo "arm_capture_check: ARM vs host: $na joint rows (host $nh): max |d xyz| = $dm m (tol $TOL_M), max |d uv| in the frame = $dp px (tol $TOL_PX), $same"
[ "$na" -gt 0 ] && [ "$na" -eq "$nh" ] && [ "$missing" -eq 0 ] || { echo "arm_capture_check: FAILED (joint rows differ in number)"; exit 1; }
awk -v dm="$dm" -v dp="$dp" -v tm="$TOL_M" -v tp="$TOL_PX" 'BEGIN { exit !(dm <= tm && dp <= tp) }' ||
  { echo "arm_capture_check: FAILED (tolerance exceeded)"; exit 1; }
echo "arm_capture_check: ok"
