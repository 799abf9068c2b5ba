#!/usr/bin/env bash
# Installs the Debian packages mtc needs that are missing (and nothing else). Idempotent: on a
# machine that has everything it only checks, in well under a second.
#   build:  g++ make libeigen3-dev libstb-dev doctest-dev
#   tools:  nodejs + npm (reference runners and validators in tools/; never linked into mtc),
#           ffmpeg (decodes franck.mp4 for tests), ca-certificates, python3 (model-building
#           scripts in tools/, e.g. tools/holistic_peer/detector_weights.py)
# Extra groups, when asked: `tools/deps.sh bench` (libopencv-dev libceres-dev), `tools/deps.sh
# fuzz` (clang libclang-rt-14-dev), `tools/deps.sh blender` (blender python3-numpy), `valgrind`,
# `strace` (mk/harden.mk), `slurm` (slurmctld slurmd munge slurm-client: the single-node cluster
# of `make test-slurm`, mk/batch.mk), `parallel` (GNU parallel, the README's batch recipe), `cross` (the aarch64 and armv7 cross compilers and qemu-user-static:
# mk/cross.mk), `cross-count` (Debian's dynamic qemu-user, which loads the instruction-count plugin
# of tools/insn_count.sh).
set -euo pipefail
want=(g++ make libeigen3-dev libstb-dev doctest-dev ffmpeg ca-certificates python3)
for g in "$@"; do
  case "$g" in
    bench) want+=(libopencv-dev libceres-dev) ;;
    fuzz) want+=(clang libclang-rt-14-dev) ;;
    blender) want+=(blender python3-numpy) ;;
    chromium) want+=(chromium) ;;
    plot) want+=(gnuplot-nox) ;;
    valgrind) want+=(valgrind) ;;
    strace) want+=(strace) ;;
    slurm) want+=(slurmctld slurmd munge slurm-client) ;;
    parallel) want+=(parallel) ;;
    cross) want+=(g++-aarch64-linux-gnu g++-arm-linux-gnueabihf qemu-user-static) ;;
    cross-count) want+=(qemu-user) ;;
    *) echo "deps.sh: unknown group '$g'" >&2; exit 2 ;;
  esac
done
missing=()
for p in "${want[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || missing+=("$p")
done
# node/npm may come from Debian or from another packaging of Node; any working pair will do.
if ! command -v node >/dev/null 2>&1 || ! command -v npm >/dev/null 2>&1; then missing+=(nodejs npm); fi
[ ${#missing[@]} -eq 0 ] && exit 0
echo "deps.sh: installing ${missing[*]}" >&2
SUDO=; [ "$(id -u)" -eq 0 ] || SUDO=sudo
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get install -y -qq "${missing[@]}" >/dev/null 2>&1 || {
  $SUDO apt-get update -qq >/dev/null
  $SUDO apt-get install -y -qq "${missing[@]}" >/dev/null
}
