#!/usr/bin/env bash
# Regenerates fuzz/corpus/ (the committed seed files of `make fuzz`): small real files from
# ffmpeg (a 24x16 crop of the public-domain astronaut.png and 4 frames of franck.mp4, in every
# Y4M colourspace the reader handles and as ffmpeg's MJPEG AVI) plus files mtc's own writers
# make (fuzz/make_corpus.cpp). Rerun after a format change: bash fuzz/make_corpus.sh
set -euo pipefail
cd "$(dirname "$0")/.."
make -j2 build/libmtc.a >/dev/null
out=fuzz/corpus
rm -rf "$out"
mkdir -p "$out"/{image,y4m,avi,container}
g++ -std=c++17 -O1 -Isrc -I/usr/include/stb fuzz/make_corpus.cpp build/libmtc.a -pthread -o build/make_corpus
build/make_corpus "$out"
photo=$(tools/assets.sh file astronaut.png)
video=$(tools/assets.sh file franck.mp4)
ff() { ffmpeg -nostdin -v error -y "$@"; }
crop="scale=48:48,crop=24:16:12:8"
ff -i "$photo" -vf "$crop" "$out/image/astronaut_24x16.png"
ff -i "$photo" -vf "$crop" -q:v 5 "$out/image/astronaut_24x16.jpg"
ff -i "$photo" -vf "$crop" -pix_fmt bgr24 "$out/image/astronaut_24x16.bmp"
ff -i "$photo" -vf "scale=16:16" -pix_fmt rgb565 "$out/image/astronaut_16x16_rgb565.bmp"
for pf in yuv420p yuvj420p yuv422p yuv444p gray; do
  ff -i "$video" -frames:v 2 -vf "scale=18:14" -pix_fmt $pf -strict -1 -f yuv4mpegpipe "$out/y4m/franck_$pf.y4m"
done
ff -i "$video" -frames:v 2 -vf "scale=17:13" -pix_fmt yuv420p -f yuv4mpegpipe "$out/y4m/franck_odd_17x13.y4m"
ff -i "$video" -frames:v 3 -vf "scale=16:16" -c:v mjpeg -q:v 8 -an "$out/avi/ffmpeg_mjpeg_16x16x3.avi"
ff -i "$video" -frames:v 2 -vf "scale=24:16" -c:v mjpeg -q:v 8 -an -write_index 0 "$out/avi/ffmpeg_noindex_24x16x2.avi" 2>/dev/null ||
  ff -i "$video" -frames:v 2 -vf "scale=24:16" -c:v mjpeg -q:v 8 -an "$out/avi/ffmpeg_24x16x2.avi"
# fuzz/fuzz_lies.cpp seeds: a 5-byte prefix (format, claimed width - 1, height - 1 as u16 LE)
# before a real seed above; the harness writes the claimed size into the file's header.
mkdir -p "$out/lies"
pre() { for b in "$@"; do printf "\\$(printf %03o "$b")"; done; }
{ pre 0 0xff 0x1f 0xff 0x1f; cat "$out/image/astronaut_24x16.png"; } > "$out/lies/png_claims_8192x8192.bin"
{ pre 1 0xff 0x3f 0xff 0x0f; cat "$out/image/astronaut_24x16.jpg"; } > "$out/lies/jpeg_claims_16384x4096.bin"
{ pre 2 0xff 0x0f 0xff 0x0f; cat "$out/image/astronaut_24x16.bmp"; } > "$out/lies/bmp_claims_4096x4096.bin"
{ pre 2 0xff 0x0f 0xff 0x0f; cat "$out/image/top_down_13x7.bmp"; } > "$out/lies/bmp_top_down_claims_4096x4096.bin"
{ pre 3 0xff 0x3f 0xff 0x0f; cat "$out/y4m/franck_yuv420p.y4m"; } > "$out/lies/y4m_claims_16384x4096.bin"
{ pre 0 0x17 0x00 0x0f 0x00; cat "$out/image/astronaut_24x16.png"; } > "$out/lies/png_true_24x16.bin"
{ pre 3 0x11 0x00 0x0d 0x00; cat "$out/y4m/franck_yuv420p.y4m"; } > "$out/lies/y4m_true_18x14.bin"
# An input the fuzzer found (a JPEG behind the BMP format byte, which the harness once treated as
# a BMP); kept so that every run replays it.
cp fixtures/io/fuzz_lies_jpeg_behind_bmp_byte.bin "$out/lies/jpeg_behind_bmp_byte.bin"
du -sh "$out"
ls -l "$out"/*
bash fuzz/make_corpus_models.sh
