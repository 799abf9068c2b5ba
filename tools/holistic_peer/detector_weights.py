#!/usr/bin/env python3
"""tools/holistic_peer/detector_weights.py HOLISTIC_PKG_DIR TFJS_MODELS_DIR OUT_DIR

Writes OUT_DIR/blazepose-detector-holistic.{json,bin}: our TFJS blazepose-detector graph with the
weights of the person detector MediaPipe Holistic runs (pose_detection.tflite inside npm
@mediapipe/holistic@0.5.1675471629's Emscripten bundle). Both are the same architecture
(tools/holistic_peer/compare_nets.py: same weight shapes), trained differently; using Holistic's
weights makes our first body ROI the one Holistic's users get.

Mapping (checked, else the script fails): every tflite CONV_2D / DEPTHWISE_CONV_2D op takes its
fp16 kernel and bias through DEQUANTIZE ops; the op is matched to the TFJS layer named in its
kernel's or output's tensor name (conv2d_N, depthwise_conv2d_N, classifier_/regressor_person_*)
whose kernel has the same shape (tflite OHWI -> TFJS HWIO, 1HWC -> HWC1). A TFJS layer without
a bias must get an all-zero tflite bias (the TFLite converter adds zero biases to bias-less
convs). The fp16 values are copied exactly (our .bin stores float16 too); 38 of the tflite's
kernels are stored sparse (pruned; DENSIFY op) and are densified here. Where the tflite clips at 6
(activation_N/Relu6) and the TFJS export has activation_N/Relu, the graph gets Relu6. The output
then goes through `weights_tool convert` like any TFJS model.
"""
import base64, json, os, re, struct, sys
from array import array


def parse_tflite(d):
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
    vec = lambda p: [ref(p) + 4 + 4 * i for i in range(u32(ref(p)))]
    ivec = lambda p: [i32(ref(p) + 4 + 4 * i) for i in range(u32(ref(p)))]
    root = table(ref(0))
    sg = table(ref(vec(field(root, 2))[0]))
    bufs = vec(field(root, 4))
    codes = []
    for c in vec(field(root, 1)):
        t = table(ref(c))
        dep, new = field(t, 0), field(t, 3)
        codes.append(max(d[dep] if dep else 0, u32(new) if new else 0))
    tensors = []
    for tp in vec(field(sg, 0)):
        t = table(ref(tp))
        shape = ivec(field(t, 0)) if field(t, 0) else []
        ty = d[field(t, 1)] if field(t, 1) else 0
        b = u32(field(t, 2)) if field(t, 2) else 0
        q = ref(field(t, 3))
        name = d[q + 4:q + 4 + u32(q)].decode()
        bt = table(ref(bufs[b]))
        dp = field(bt, 0)
        data = None
        if dp and u32(ref(dp)):
            data = d[ref(dp) + 4:ref(dp) + 4 + u32(ref(dp))]
        elif field(bt, 1) and field(bt, 2):  # Buffer.offset / size: data stored after the flatbuffer
            off, size = struct.unpack_from('<Q', d, field(bt, 1))[0], struct.unpack_from('<Q', d, field(bt, 2))[0]
            if off > 1:
                data = d[off:off + size]
        sp = None
        if field(t, 6):  # SparsityParameters: traversal_order, block_map, dim_metadata
            st = table(ref(field(t, 6)))
            dims = []
            for dm in vec(field(st, 2)):
                mt = table(ref(dm))
                md = dict(format=d[field(mt, 0)] if field(mt, 0) else 0,
                          dense_size=i32(field(mt, 1)) if field(mt, 1) else 0)
                for key, tf_, vf in (("segments", 2, 3), ("indices", 4, 5)):
                    if field(mt, vf):
                        kind = d[field(mt, tf_)]
                        vt_ = table(ref(field(mt, vf)))
                        q = ref(field(vt_, 0))
                        n = u32(q)
                        fmt = {1: '<%di', 2: '<%dH', 3: '<%dB'}[kind] % n
                        md[key] = list(struct.unpack_from(fmt, d, q + 4))
                dims.append(md)
            sp = dict(trav=ivec(field(st, 0)), block_map=ivec(field(st, 1)) if field(st, 1) else [], dims=dims)
        tensors.append(dict(shape=shape, type=ty, name=name, data=data, sparsity=sp))
    ops = []
    for opp in vec(field(sg, 3)):
        t = table(ref(opp))
        oi = u32(field(t, 0)) if field(t, 0) else 0
        ops.append(dict(code=codes[oi], ins=ivec(field(t, 1)), outs=ivec(field(t, 2))))
    return tensors, ops


def densify(t):
    """fp16 words of a TFLite sparse tensor in dense row-major order (TFLite's format: values in
    traversal order; DENSE levels count dense_size, SPARSE_CSR levels list indices per parent)."""
    vals = array("H", t["data"])
    if not t.get("sparsity"):
        return vals
    shape, sp = t["shape"], t["sparsity"]
    rank, trav, bmap, dims = len(shape), sp["trav"], sp["block_map"], sp["dims"]
    total = 1
    for x in shape:
        total *= x
    out = array("H", bytes(2 * total))
    idx = [0] * len(trav)
    level_of = {dim: lv for lv, dim in enumerate(trav)}
    bsize = {bd: dims[level_of[rank + k]]["dense_size"] for k, bd in enumerate(bmap)}
    strides = [1] * rank
    for k in range(rank - 2, -1, -1):
        strides[k] = strides[k + 1] * shape[k + 1]
    vi = [0]

    def rec(level, pos):
        if level == len(trav):
            off = 0
            for dd in range(rank):
                c = idx[level_of[dd]]
                if dd in bsize:
                    c = c * bsize[dd] + idx[level_of[rank + bmap.index(dd)]]
                off += c * strides[dd]
            out[off] = vals[vi[0]]
            vi[0] += 1
            return
        md = dims[level]
        if md["format"] == 0:
            for i in range(md["dense_size"]):
                idx[level] = i
                rec(level + 1, pos * md["dense_size"] + i)
        else:
            seg, ind = md["segments"], md["indices"]
            for j in range(seg[pos], seg[pos + 1]):
                idx[level] = ind[j]
                rec(level + 1, j)

    rec(0, 0)
    if vi[0] != len(vals):
        sys.exit(f"{t['name']}: densify used {vi[0]} of {len(vals)} values")
    return out


LAYER = re.compile(r'model_1/model/((?:depthwise_)?conv2d(?:_\d+)?|(?:classifier|regressor)_person_\d+_NO_PRUNING)/')


def main():
    pkg, models, out = sys.argv[1:4]
    loader = open(os.path.join(pkg, "holistic_solution_packed_assets_loader.js")).read()
    m = re.search(r'"filename":\s*"[^"]*pose_detection\.tflite",\s*"start":\s*(\d+),\s*"end":\s*(\d+)', loader)
    if not m:
        sys.exit("pose_detection.tflite not listed in the holistic package's loader")
    with open(os.path.join(pkg, "holistic_solution_packed_assets.data"), "rb") as f:
        f.seek(int(m.group(1)))
        d = f.read(int(m.group(2)) - int(m.group(1)))
    tensors, ops = parse_tflite(d)
    # DEQUANTIZE (6) and DENSIFY (124) lead from a conv's fp32 weight input back to the stored
    # fp16 constant (dense, or sparse and densified here)
    deq = {o["outs"][0]: o["ins"][0] for o in ops if o["code"] in (6, 124)}
    def source(i):
        while i in deq:
            i = deq[i]
        return i
    j = json.load(open(os.path.join(models, "blazepose-detector.json")))
    layers = {}  # TFJS layer -> {"kernel": (index, shape), "bias": ...}
    manifest = [w for g in j["weightsManifest"] for w in g["weights"]]
    for k, w in enumerate(manifest):
        mm = re.match(r'StatefulPartitionedCall/model/([^/]+)/', w["name"])
        if w["dtype"] != "float32" or not mm:
            continue
        if w.get("quantization", {}).get("dtype") != "float16":
            sys.exit(f"{w['name']}: expected float16 storage")
        layers.setdefault(mm.group(1), {})["kernel" if len(w["shape"]) == 4 else "bias"] = (k, w["shape"])

    def canon(s):
        return [s[1], s[2], s[3], 1] if s[0] == 1 and len(s) == 4 and s[3] > 1 else [s[1], s[2], s[3], s[0]]

    convs = []
    for o in ops:
        if o["code"] not in (3, 4):  # CONV_2D, DEPTHWISE_CONV_2D
            continue
        wt = tensors[source(o["ins"][1])]
        bt = tensors[source(o["ins"][2])]
        if wt["type"] != 1 or bt["type"] != 1:
            sys.exit(f"{wt['name']}: expected fp16 kernel and bias")
        names = set(LAYER.findall(wt["name"])) | set(LAYER.findall(tensors[o["outs"][0]]["name"]))
        names |= set(LAYER.findall(tensors[o["ins"][1]]["name"]))
        cands = [n for n in names if n in layers and layers[n]["kernel"][1] == canon(wt["shape"])
                 and (n.startswith("depthwise") == (o["code"] == 4))]
        convs.append((o, wt, bt, cands))
    assigned = {}
    for o, wt, bt, cands in sorted(convs, key=lambda c: len(c[3])):
        free = [c for c in cands if c not in assigned]
        if len(free) != 1:
            sys.exit(f"tflite op with kernel {wt['name']}: candidates {free}, expected exactly one")
        assigned[free[0]] = (wt, bt)
    if set(assigned) != set(layers):
        sys.exit(f"unmatched TFJS layers: {sorted(set(layers) - set(assigned))}")
    payload = {}
    for name, (wt, bt) in assigned.items():
        s = wt["shape"]
        src = densify(wt)
        if s[0] == 1 and s[3] > 1:  # depthwise 1HWC: already H, W, C order
            dst = src
        else:  # conv OHWI -> HWIO
            O, H, W, I = s
            dst = array("H", bytes(2 * len(src)))
            for o_ in range(O):
                for h in range(H):
                    for w_ in range(W):
                        base = ((o_ * H + h) * W + w_) * I
                        for i in range(I):
                            dst[((h * W + w_) * I + i) * O + o_] = src[base + i]
        payload[layers[name]["kernel"][0]] = dst.tobytes()
        bias = densify(bt)
        if "bias" in layers[name]:
            if list(layers[name]["bias"][1]) != [len(bias)]:
                sys.exit(f"{name}: bias length {len(bias)}, expected {layers[name]['bias'][1]}")
            payload[layers[name]["bias"][0]] = bias.tobytes()
        elif any(v & 0x7fff for v in bias):
            sys.exit(f"{name}: TFJS has no bias but the tflite bias is not zero")
    # new .bin: manifest order, fp16 float tensors from the tflite, everything else copied
    old = open(os.path.join(models, "blazepose-detector.bin"), "rb").read()
    pos, blob = 0, bytearray()
    for k, w in enumerate(manifest):
        n = 1
        for x in w["shape"]:
            n *= x
        size = n * (2 if w.get("quantization", {}).get("dtype") == "float16" else 4)
        blob += payload.get(k, old[pos:pos + size])
        pos += size
    if pos != len(old) or len(blob) != len(old):
        sys.exit("weight sizes do not add up to the .bin")
    if len(payload) != sum(1 + ("bias" in v) for v in layers.values()):
        sys.exit("not every float tensor was replaced")
    # activations: where the tflite graph clips at 6 (its op output is named activation_N/Relu6)
    # the TFJS export has a plain Relu (activation_N/Relu); use the tflite's (the weights were
    # trained with it)
    tfl_relu6 = {m.group(1) for t in tensors for m in [re.match(r'model_1/model/(activation(?:_\d+)?)/Relu6', t["name"])] if m}
    switched = 0
    for n in j["modelTopology"]["node"]:
        mm = re.match(r'StatefulPartitionedCall/model/(activation(?:_\d+)?)/Relu$', n["name"])
        if not mm:
            continue
        if mm.group(1) not in tfl_relu6:
            sys.exit(f"{n['name']}: no Relu6 of that name in the tflite")
        if n["op"] == "Relu":
            n["op"] = "Relu6"
        elif n["op"] == "_FusedConv2D":
            ops_ = n["attr"]["fused_ops"]["list"]["s"]
            relu = base64.b64encode(b"Relu").decode()
            if ops_.count(relu) != 1:
                sys.exit(f"{n['name']}: expected one fused Relu")
            ops_[ops_.index(relu)] = base64.b64encode(b"Relu6").decode()
        else:
            sys.exit(f"{n['name']}: unexpected op {n['op']}")
        switched += 1
    os.makedirs(out, exist_ok=True)
    j["weightsManifest"] = [{"paths": ["blazepose-detector-holistic.bin"], "weights": manifest}]
    json.dump(j, open(os.path.join(out, "blazepose-detector-holistic.json"), "w"))
    open(os.path.join(out, "blazepose-detector-holistic.bin"), "wb").write(blob)
    print(f"{len(assigned)} layers, {len(payload)} tensors from pose_detection.tflite, {switched} Relu -> Relu6 -> {out}")


if __name__ == "__main__":
    main()
