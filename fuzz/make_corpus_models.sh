#!/usr/bin/env bash
# Regenerates the seeds of the model-side fuzz targets (fuzz/corpus/{net,model,tfjs,json}/) from
# real files: the smallest pinned TFJS model that mtc converts (antispoof: 12 ops, 8.7 KB json),
# its .mtcnet made by weights_tool, a reduced copy of models/body.mtcmodel (make_corpus
# --reduce-body), and params.jsonl written by `mtc capture` on messi5.jpg and on a frame with
# nobody in it. Needs build/weights_tool, build/mtc and models/ (make). Called by make_corpus.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
out=fuzz/corpus
rm -rf "$out"/{net,model,tfjs,json}
mkdir -p "$out"/{net,model,tfjs,json}
tfjs=$(bash tools/assets.sh models-dir)
make -j2 build/libmtc.a build/weights_tool build/mtc >/dev/null
[ -x build/make_corpus ] || g++ -std=c++17 -O1 -Isrc -I/usr/include/stb fuzz/make_corpus.cpp build/libmtc.a -pthread -o build/make_corpus
cp "$tfjs/antispoof.json" "$out/tfjs/antispoof.json"
build/weights_tool convert "$tfjs/antispoof.json" -o "$out/net/antispoof_f16.mtcnet" --dtype f16 >/dev/null
build/make_corpus --reduce-body models/body.mtcmodel "$out/model/body_reduced.mtcmodel"
cp "$tfjs/antispoof.json" "$out/json/tfjs_antispoof.json"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
build/mtc capture "$(bash tools/assets.sh file messi5.jpg)" -o "$tmp/p" --models models --quiet >/dev/null
head -c 60000 "$tmp/p/params.jsonl" > "$out/json/params_messi5.jsonl"
ffmpeg -nostdin -v error -y -f lavfi -i color=c=gray:s=64x48 -frames:v 1 "$tmp/empty.png"
build/mtc capture "$tmp/empty.png" -o "$tmp/e" --models models --quiet >/dev/null
cp "$tmp/e/params.jsonl" "$out/json/params_nobody.jsonl"
du -sh "$out"/{net,model,tfjs,json}
