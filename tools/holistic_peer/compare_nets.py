#!/usr/bin/env python3
"""tools/holistic_peer/compare_nets.py HOLISTIC_PKG_DIR TFJS_MODELS_DIR

Are our TFJS nets the ones MediaPipe Holistic runs? Extracts Holistic's .tflite files from its
Emscripten bundle (holistic_solution_packed_assets.data, offsets from *_loader.js), reads each
flatbuffer's constant tensors (a minimal reader of the TFLite schema: Model.subgraphs[0].tensors
shape/type/buffer/name, Model.buffers), and compares with the TFJS model of the same role:
  - float parameter count and tensor shapes (TFLite OHWI / 1HWC put in TFJS HWIO / HWC1 order),
  - weight bytes: the share of 16-byte fp16 chunks of our .bin that occur verbatim in the tflite,
    and of our bias vectors (1-D: the same element order in both formats) found whole; equal
    weights give hits (conv kernels are stored transposed, so not every chunk), others none.
HOLISTIC_PKG_DIR: node_modules/@mediapipe/holistic of npm @mediapipe/holistic@0.5.1675471629
(tools/holistic_peer/run.sh installs it under build/holistic_peer/). Prints a table; no output files.
"""
import collections, json, os, re, struct, sys

PAIRS = [("pose_detection/pose_detection.tflite", "blazepose-detector"),
         ("hand_landmark/hand_landmark_full.tflite", "handlandmark-full"),
         ("face_landmark/face_landmark.tflite", "facemesh")]


def tflite_consts(d):
    u32 = lambda o: struct.unpack_from('<I', d, o)[0]
    i32 = lambda o: struct.unpack_from('<i', d, o)[0]

    def table(o):
        vt = o - i32(o)
        n = (struct.unpack_from('<H', d, vt)[0] - 4) // 2
        return o, [struct.unpack_from('<H', d, vt + 4 + 2 * i)[0] for i in range(n)]

    def field(t, i):
        o, offs = t
        return o + offs[i] if i < len(offs) and offs[i] else None

    ref = lambda p: p + u32(p)

    def vec(p):
        p = ref(p)
        return [p + 4 + 4 * i for i in range(u32(p))]

    root = table(ref(0))
    sg = table(ref(vec(field(root, 2))[0]))
    bufs = vec(field(root, 4))
    out = []
    for tp in vec(field(sg, 0)):
        t = table(ref(tp))
        sp = field(t, 0)
        shape = [i32(ref(sp) + 4 + 4 * k) for k in range(u32(ref(sp)))] if sp else []
        ty = d[field(t, 1)] if field(t, 1) else 0
        b = u32(field(t, 2)) if field(t, 2) else 0
        dp = field(table(ref(bufs[b])), 0)
        if dp and u32(ref(dp)) > 0 and ty == 1:  # fp16 constants (the weights)
            out.append(shape)
    return out


def canon(s):
    if len(s) == 4 and s[0] == 1 and s[3] > 1:
        return (s[1], s[2], s[3], 1)  # depthwise 1HWC -> HWC1
    if len(s) == 4:
        return (s[1], s[2], s[3], s[0])  # conv OHWI -> HWIO
    return tuple(s)


def main():
    pkg, models = sys.argv[1], sys.argv[2]
    loader = open(os.path.join(pkg, "holistic_solution_packed_assets_loader.js")).read()
    data = open(os.path.join(pkg, "holistic_solution_packed_assets.data"), "rb").read()
    files = {m[0]: (int(m[1]), int(m[2])) for m in
             re.findall(r'"filename":\s*"([^"]+)",\s*"start":\s*(\d+),\s*"end":\s*(\d+)', loader)}
    print("| holistic tflite | ours | tflite fp16 params | ours float params | shapes only in tflite | "
          "shapes only in ours | 16-byte chunks of ours found in tflite | bias vectors found verbatim |")
    print("|---|---|---:|---:|---|---|---:|---:|")
    for tfl, ours in PAIRS:
        key = next(k for k in files if k.endswith(tfl))
        s, e = files[key]
        d = data[s:e]
        shapes = tflite_consts(d)
        j = json.load(open(os.path.join(models, ours + ".json")))
        tf = [w["shape"] for g in j["weightsManifest"] for w in g["weights"] if w["dtype"] == "float32"]
        count = lambda ss: sum(int(__import__("math").prod(x)) for x in ss)
        A = collections.Counter(canon(x) for x in shapes)
        B = collections.Counter(tuple(x) for x in tf)
        b = open(os.path.join(models, ours + ".bin"), "rb").read()
        step = max(2, (len(b) // 400) & ~1)
        offs = range(0, len(b) - 16, step)
        hits = sum(1 for o in offs if d.find(b[o:o + 16]) >= 0)
        # 1-D tensors (biases: same element order in both formats) found verbatim
        pos, nb, nb_hit = 0, 0, 0
        for g in j["weightsManifest"]:
            for w in g["weights"]:
                n = int(__import__("math").prod(w["shape"]))
                size = n * (2 if w.get("quantization", {}).get("dtype") == "float16" else 4)
                if w["dtype"] == "float32" and len(w["shape"]) == 1 and n >= 8:
                    nb += 1
                    nb_hit += d.find(b[pos:pos + size]) >= 0
                pos += size
        print(f"| {tfl} | {ours} | {count(shapes)} | {count(tf)} | {sum((A - B).values())} | "
              f"{sum((B - A).values())} | {hits}/{len(offs)} | {nb_hit}/{nb} |")


if __name__ == "__main__":
    main()
