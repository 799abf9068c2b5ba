#!/usr/bin/env python3
"""tools/holistic_peer/graph_outputs.py PKG_DIR OUT_DIR

Writes OUT_DIR/holistic.binarypb and OUT_DIR/holistic.js: the graph and loader of npm
@mediapipe/holistic@0.5.1675471629 (PKG_DIR) with two more streams reported to the page:
  mtc_pose_detection  the person detection (mediapipe.Detection proto), on frames that ran it
  mtc_pose_roi        the body ROI for the next frame, from this frame's alignment landmarks after
                      the one-euro filter (mediapipe.NormalizedRect proto)
Both are outputs the HolisticLandmarkGpu subgraph already declares (POSE_DETECTION, POSE_ROI);
the packaged graph just does not connect them. Connecting an output adds an observer and changes
no computation (checked: landmarks byte-identical to the unpatched package on 29 franck frames).
The page receives the serialized protos (listener type "proto" without a transform); drive.js
decodes them. Fails if the package does not have the expected shape.
"""
import os
import sys

NODE = b"HolisticLandmarkGpu"
ADD = [b"POSE_DETECTION:mtc_pose_detection", b"POSE_ROI:mtc_pose_roi"]


def varint(b, i):
    v = s = 0
    while True:
        c = b[i]
        i += 1
        v |= (c & 0x7F) << s
        s += 7
        if c < 0x80:
            return v, i


def put_varint(v):
    out = bytearray()
    while True:
        c, v = v & 0x7F, v >> 7
        out.append(c | (0x80 if v else 0))
        if not v:
            return bytes(out)


def fields(b):
    """Top-level fields of a protobuf message: [(number, wire type, raw value)]."""
    i, out = 0, []
    while i < len(b):
        key, i = varint(b, i)
        num, wt = key >> 3, key & 7
        if wt == 0:
            v, i = varint(b, i)
        elif wt == 2:
            n, i = varint(b, i)
            v, i = b[i:i + n], i + n
        elif wt == 5:
            v, i = b[i:i + 4], i + 4
        elif wt == 1:
            v, i = b[i:i + 8], i + 8
        else:
            sys.exit(f"graph_outputs.py: unsupported wire type {wt}")
        out.append((num, wt, v))
    return out


def serialize(fs):
    out = bytearray()
    for num, wt, v in fs:
        out += put_varint(num << 3 | wt)
        if wt == 0:
            out += put_varint(v)
        elif wt == 2:
            out += put_varint(len(v)) + v
        else:
            out += v
    return bytes(out)


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    pkg, out = sys.argv[1:]
    graph = open(os.path.join(pkg, "holistic.binarypb"), "rb").read()
    # CalculatorGraphConfig.node = 1; Node.calculator = 2, Node.output_stream = 4
    top, found = [], 0
    for num, wt, v in fields(graph):
        if num == 1 and wt == 2:
            node = fields(v)
            if any(n == 2 and x == NODE for n, _, x in node):
                last = max(k for k, (n, _, _) in enumerate(node) if n == 4)
                node[last + 1:last + 1] = [(4, 2, s) for s in ADD]
                v = serialize(node)
                found += 1
        top.append((num, wt, v))
    if found != 1:
        sys.exit(f"graph_outputs.py: {found} {NODE.decode()} nodes in holistic.binarypb, expected 1")
    js = open(os.path.join(pkg, "holistic.js")).read()
    wants = 'image_transformed multi_face_geometry".split(" ")'
    outs = 'multiFaceGeometry:{type:"proto_list",stream:"multi_face_geometry",transform:Zd}'
    if js.count(wants) != 1 or js.count(outs) != 1:
        sys.exit("graph_outputs.py: holistic.js listener not as expected (another package version?)")
    js = js.replace(wants, 'image_transformed multi_face_geometry mtc_pose_detection mtc_pose_roi".split(" ")')
    js = js.replace(outs, outs + ',mtcPoseDetection:{type:"proto",stream:"mtc_pose_detection"},'
                    'mtcPoseRoi:{type:"proto",stream:"mtc_pose_roi"}')
    os.makedirs(out, exist_ok=True)
    open(os.path.join(out, "holistic.binarypb"), "wb").write(serialize(top))
    open(os.path.join(out, "holistic.js"), "w").write(js)


if __name__ == "__main__":
    main()
