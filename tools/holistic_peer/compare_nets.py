#!/usr/bin/env python3
"""tools/holistic_peer/compare_nets.py HOLISTIC_PKG_DIR TFJS_MODELS_DIR [HOLISTIC_TGZ]

Are our TFJS nets the ones MediaPipe Holistic runs? Takes Holistic's .tflite files from its
Emscripten bundle (holistic_solution_packed_assets.data, offsets from *_loader.js) or, for the
pose landmark nets, from the package's own files (HOLISTIC_PKG_DIR, else the npm .tgz), reads each
flatbuffer's constant tensors (detector_weights.parse_tflite, the one TFLite reader of these
tools), and compares with the TFJS model of the same role:
  - float parameter count and tensor shapes (TFLite OHWI / 1HWC put in TFJS HWIO / HWC1 order),
  - weight bytes: the share of 16-byte fp16 chunks of our .bin that occur verbatim in the tflite,
    and of our bias vectors (1-D: the same element order in both formats) found whole; equal
    weights give hits (conv kernels are stored transposed, so not every chunk), others none;
  - for the bias vectors not found whole: the largest element difference to the nearest tflite
    vector of the same length (fp16 rounding of a differently folded batch norm gives ~1e-3).
`make compare-nets` runs it on the pinned package. HOLISTIC_PKG_DIR: node_modules/@mediapipe/holistic of npm @mediapipe/holistic@0.5.1675471629
(tools/holistic_peer/run.sh installs it under build/holistic_peer/). Prints a table; no output files.
"""
import collections, json, math, os, re, struct, sys, tarfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from detector_weights import parse_tflite  # noqa: E402  (one TFLite flatbuffer reader for both tools)

# (tflite inside the package, our TFJS model). Packed: inside holistic_solution_packed_assets.data;
# the pose landmark nets are plain files of the npm package (Holistic loads the one its
# modelComplexity names; the default, 1, is pose_landmark_full.tflite).
PAIRS = [("pose_detection/pose_detection.tflite", "blazepose-detector"),
         ("pose_landmark_lite.tflite", "blazepose-lite"),
         ("pose_landmark_full.tflite", "blazepose-full"),
         ("pose_landmark_heavy.tflite", "blazepose-heavy"),
         ("hand_landmark/hand_landmark_full.tflite", "handlandmark-full"),
         ("face_landmark/face_landmark.tflite", "facemesh"),
         # nets of Holistic's part pipelines we do not run (yet): its face re-crop detector, and
         # the palm detector its package ships (Holistic's own graph re-finds hands from the pose)
         ("face_detection/face_detection_short_range.tflite", "facemesh-detection-short"),
         ("palm_detection/palm_detection_full.tflite", "handdetect")]


def tflite_consts(d):
    """Shapes of the fp16 constant tensors (the weights)."""
    tensors, _ = parse_tflite(d)
    return [t["shape"] for t in tensors if t["type"] == 1 and t["data"]]


def fp16_vectors(d):
    """The tflite's 1-D fp16 constants (biases), as tuples of floats, by length."""
    tensors, _ = parse_tflite(d)
    out = collections.defaultdict(list)
    for t in tensors:
        if t["type"] == 1 and t["data"] and len(t["shape"]) == 1 and not t.get("sparsity"):
            out[t["shape"][0]].append(struct.unpack("<%de" % t["shape"][0], t["data"]))
    return out


def canon(s):
    if len(s) == 4 and s[0] == 1 and s[3] > 1:
        return (s[1], s[2], s[3], 1)  # depthwise 1HWC -> HWC1
    if len(s) == 4:
        return (s[1], s[2], s[3], s[0])  # conv OHWI -> HWIO
    return tuple(s)


def main():
    if len(sys.argv) not in (3, 4):
        sys.exit(__doc__)
    pkg, models = sys.argv[1], sys.argv[2]
    tgz = sys.argv[3] if len(sys.argv) == 4 else None
    loader = open(os.path.join(pkg, "holistic_solution_packed_assets_loader.js")).read()
    data = open(os.path.join(pkg, "holistic_solution_packed_assets.data"), "rb").read()
    files = {m[0]: (int(m[1]), int(m[2])) for m in
             re.findall(r'"filename":\s*"([^"]+)",\s*"start":\s*(\d+),\s*"end":\s*(\d+)', loader)}
    def tflite_bytes(name):
        key = next((k for k in files if k.endswith("/" + name)), None)
        if key:
            s, e = files[key]
            return data[s:e]
        if os.path.exists(os.path.join(pkg, name)):
            return open(os.path.join(pkg, name), "rb").read()
        if tgz:
            with tarfile.open(tgz) as t:
                return t.extractfile("package/" + name).read()
        sys.exit(f"{name}: not in the packed assets nor in {pkg}; give the npm .tgz as third argument")

    print("| holistic tflite | ours | tflite fp16 params | ours float params | shapes only in tflite | "
          "shapes only in ours | 16-byte chunks of ours found in tflite | bias vectors found verbatim | "
          "others: max abs diff to the nearest tflite vector |")
    print("|---|---|---:|---:|---|---|---:|---:|---:|")
    for tfl, ours in PAIRS:
        d = tflite_bytes(tfl)
        vecs = fp16_vectors(d)
        shapes = tflite_consts(d)
        j = json.load(open(os.path.join(models, ours + ".json")))
        tf = [w["shape"] for g in j["weightsManifest"] for w in g["weights"] if w["dtype"] == "float32"]
        count = lambda ss: sum(int(math.prod(x)) for x in ss)
        A = collections.Counter(canon(x) for x in shapes)
        B = collections.Counter(tuple(x) for x in tf)
        b = open(os.path.join(models, ours + ".bin"), "rb").read()
        step = max(2, (len(b) // 400) & ~1)
        offs = range(0, len(b) - 16, step)
        hits = sum(1 for o in offs if d.find(b[o:o + 16]) >= 0)
        # 1-D tensors (biases: same element order in both formats) found verbatim
        # ... and for the others, how far they are from the nearest tflite vector of that length
        # (fp16 rounding of a differently folded batch norm: ~1e-3; another training: O(1))
        pos, nb, nb_hit, worst = 0, 0, 0, 0.0
        for g in j["weightsManifest"]:
            for w in g["weights"]:
                n = int(math.prod(w["shape"]))
                f16 = w.get("quantization", {}).get("dtype") == "float16"
                size = n * (2 if f16 else 4)
                if w["dtype"] == "float32" and len(w["shape"]) == 1 and n >= 8:
                    nb += 1
                    if d.find(b[pos:pos + size]) >= 0:
                        nb_hit += 1
                    else:
                        v = struct.unpack("<%d%s" % (n, "e" if f16 else "f"), b[pos:pos + size])
                        near = min((max(abs(x - y) for x, y in zip(v, c)) for c in vecs.get(n, [])),
                                   default=float("inf"))
                        worst = max(worst, near)
                pos += size
        tail = f"{worst:.3g}" if nb_hit < nb else "-"
        print(f"| {tfl} | {ours} | {count(shapes)} | {count(tf)} | {sum((A - B).values())} | "
              f"{sum((B - A).values())} | {hits}/{len(offs)} | {nb_hit}/{nb} | {tail} |")


if __name__ == "__main__":
    main()
