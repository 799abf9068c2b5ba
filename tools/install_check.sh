#!/usr/bin/env bash
# tools/install_check.sh — `make install` into a temporary prefix, then, from an unrelated folder
# with no models/: the installed mtc captures messi5.jpg without --models (it finds
# PREFIX/share/mtc/models), a C program builds against the installed library through pkg-config
# (mtc.pc), and `make uninstall` leaves no file behind. Exit 1 on the first failure.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
T=$(mktemp -d); trap 'rm -rf "$T"' EXIT
P=$T/prefix
make --no-print-directory -s install PREFIX="$P" > "$T/install.log" || { cat "$T/install.log"; exit 1; }
for f in bin/mtc lib/libmtc.a include/mtc.h lib/pkgconfig/mtc.pc share/mtc/models/body.mtcmodel; do
  [ -f "$P/$f" ] || { echo "install_check: $P/$f missing after make install" >&2; exit 1; }
done
IMG=$(bash tools/assets.sh file messi5.jpg)
mkdir -p "$T/elsewhere" && cd "$T/elsewhere"
env -u MTC_MODELS "$P/bin/mtc" capture "$IMG" -o out --quiet > "$T/capture.log" 2>&1 ||
  { cat "$T/capture.log"; echo "install_check: installed mtc capture failed (models not found?)" >&2; exit 1; }
[ -s out/joints.csv ] || { echo "install_check: no joints.csv" >&2; exit 1; }
echo "install_check: installed mtc captured $(($(wc -l < out/joints.csv) - 1)) joint rows from $PWD"
if command -v pkg-config > /dev/null; then
  # shellcheck disable=SC2046
  cc -std=c99 "$ROOT/examples/capture_example.c" -c -o ex.o $(PKG_CONFIG_PATH=$P/lib/pkgconfig pkg-config --cflags mtc)
  # shellcheck disable=SC2046
  c++ ex.o -o ex $(PKG_CONFIG_PATH=$P/lib/pkgconfig pkg-config --libs --static mtc)
  echo "install_check: examples/capture_example.c built with pkg-config mtc"
fi
cd "$ROOT"
make --no-print-directory -s uninstall PREFIX="$P" > /dev/null
left=$(find "$P" -type f | wc -l)
[ "$left" -eq 0 ] || { find "$P" -type f; echo "install_check: $left files left after make uninstall" >&2; exit 1; }
echo "install_check: make uninstall removed every installed file"
