#!/usr/bin/env bash
# tools/insn_count.sh MTC [NET...] — guest instructions per forward pass of each net, NEON against
# scalar, for an ARM build of mtc run under Debian's qemu-user (docs/arm.md: the speed proxy while
# there is no ARM hardware). tools/insn_count/insn_count.c (a QEMU TCG plugin counting executed
# guest instructions) is built with the host C compiler; `mtc nn-run NET messi5.jpg --threads 1`
# runs with --repeat 1 and --repeat 3, and (count_3 - count_1) / 2 is one forward pass (loading,
# preprocessing and printing cancel). Scalar: MTC_SIMD=scalar (the portable kernels_fast.cpp
# build, itself auto-vectorised by GCC where it can); NEON: the default level.
#   QEMU (default qemu-aarch64; qemu-arm for an armv7 build): the dynamic emulator of Debian's
#   qemu-user package (tools/deps.sh cross-count); qemu-user-static cannot load plugins.
# tools/insn_count.sh --test MTC_TESTS CASE... — instructions of whole test cases of the ARM
# mtc_tests (doctest -tc=CASE, MTC_ROOT set) at MTC_SIMD=scalar and at the default level: for
# kernels outside the nets, such as the Farneback flow ("synthetic pairs from a photo..." runs
# only the flow at the default level). The counts include the case's own setup, the same at both
# levels, so the ratio understates the kernels' own.
set -euo pipefail
if [ "${1:-}" = --test ]; then
  shift
  TESTS=$1; shift
  QEMU=${QEMU:-qemu-aarch64}
  cd "$(dirname "$0")/.."
  OUT=$(dirname "$TESTS")
  cc -O2 -shared -fPIC -fvisibility=hidden -o "$OUT/insn_count.so" tools/insn_count/insn_count.c
  case "$(file -b "$TESTS")" in *aarch64*) LDP=/usr/aarch64-linux-gnu ;; *ARM*) LDP=/usr/arm-linux-gnueabihf ;; *) LDP=/ ;; esac
  printf '%-60s %16s %16s %8s\n' "test case" "scalar insn" "neon insn" ratio
  for tc in "$@"; do
    c=()
    for simd in scalar neon; do
      c+=("$(MTC_ROOT=$PWD MTC_SIMD=$simd QEMU_LD_PREFIX=$LDP "$QEMU" -plugin "$OUT/insn_count.so" "$TESTS" -tc="$tc" \
        2>&1 >/dev/null | sed -n 's/^insn_count: //p')")
    done
    awk -v tc="$tc" -v s="${c[0]}" -v n="${c[1]}" 'BEGIN { printf "%-60s %16.0f %16.0f %8.2f\n", substr(tc, 1, 60), s, n, s / n }'
  done
  exit 0
fi
MTC=$1; shift
NETS=${*:-blazepose-detector-holistic blazepose-lite blazepose-full handlandmark-full facemesh}
QEMU=${QEMU:-qemu-aarch64}
cd "$(dirname "$0")/.."
OUT=$(dirname "$MTC")
cc -O2 -shared -fPIC -fvisibility=hidden -o "$OUT/insn_count.so" tools/insn_count/insn_count.c
IMG=$(bash tools/assets.sh file messi5.jpg)
case "$(file -b "$MTC")" in *aarch64*) LDP=/usr/aarch64-linux-gnu ;; *ARM*) LDP=/usr/arm-linux-gnueabihf ;; *) LDP=/ ;; esac
count() {  # simd repeat net -> instructions
  MTC_SIMD=$1 QEMU_LD_PREFIX=$LDP "$QEMU" -plugin "$OUT/insn_count.so" "$MTC" nn-run "$3" "$IMG" --threads 1 \
    --repeat "$2" --models "${MTC_MODELS:-models}" 2>&1 >/dev/null | sed -n 's/^insn_count: //p'
}
printf '%-30s %16s %16s %8s\n' net "scalar insn/pass" "neon insn/pass" ratio
for net in $NETS; do
  s1=$(count scalar 1 "$net"); s3=$(count scalar 3 "$net")
  n1=$(count neon 1 "$net"); n3=$(count neon 3 "$net")
  s=$(((s3 - s1) / 2)); n=$(((n3 - n1) / 2))
  awk -v net="$net" -v s="$s" -v n="$n" 'BEGIN { printf "%-30s %16.0f %16.0f %8.2f\n", net, s, n, s / n }'
done
