#!/usr/bin/env bash
# Prints one FMA process alone, then two at once (see fma_pair.cpp).
set -euo pipefail
d=$(mktemp -d); trap 'rm -rf "$d"' EXIT
g++ -O2 -mavx512f "$(dirname "$0")/fma_pair.cpp" -o "$d/fma"
echo "one process:";   "$d/fma"
echo "two processes:"; "$d/fma" & "$d/fma"; wait
