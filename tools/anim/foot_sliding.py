#!/usr/bin/env python3
# tools/anim/foot_sliding.py — foot sliding and MPJPE of an mtc capture against ground truth
# (README "Feet"), the way WHAM and GVHMR report sliding: the mean displacement of a foot
# joint between consecutive frames while the ground truth has that foot in contact, mm/frame.
#   python3 tools/anim/foot_sliding.py GT_DIR OUT_DIR
# GT_DIR: `track_eval synth --write GT_DIR` (gt_joints.csv: the 22 body joints per frame, camera
# frame, metres). OUT_DIR: `mtc capture GT_DIR -o OUT_DIR` (joints.csv, motion.bvh, world.json).
# Contact (ground truth): the joint is within 3 cm of its lowest height over the clip in both
# frames (track_eval's camera is level, so height is −y), for the ankles and the toes (joints 7,
# 8, 10, 11). (A speed test does not work here: the retargeted CMU feet of the synthetic clip
# never rest, 5 mm/frame at the least; the ground truth's own sliding is printed as gt_sliding.) Predictions are compared in the
# camera frame (the synthetic camera is static, so a displacement there is one in the world):
# joints.csv as written per frame, and motion.bvh (forward kinematics of its ZXY Euler channels,
# mapped from the world frame with world.json), which carries the contact clean-up.
# MPJPE: mean |x − x_gt| over the 22 body joints after subtracting the pelvis, mm.
# Prints "RESULT sliding_csv=… sliding_bvh=… mpjpe_csv=… mpjpe_bvh=… contacts=…".
import json
import math
import re
import sys

BODY_MIXAMO = ["Hips", "LeftUpLeg", "RightUpLeg", "Spine", "LeftLeg", "RightLeg", "Spine1", "LeftFoot", "RightFoot",
               "Spine2", "LeftToeBase", "RightToeBase", "Neck", "LeftShoulder", "RightShoulder", "Head", "LeftArm",
               "RightArm", "LeftForeArm", "RightForeArm", "LeftHand", "RightHand"]
FEET = [7, 8, 10, 11]


def read_gt(path):
    frames = []
    for line in open(path):
        if line.startswith("#"):
            continue
        v = [float(x) for x in line.split(",")]
        frames.append([v[1 + 3 * j:4 + 3 * j] for j in range(22)])
    return frames


def read_csv(path):
    out = {}
    for line in open(path):
        if line.startswith("frame"):
            continue
        f, t, j, name, x, y, z, u, v = line.strip().split(",")[:9]
        if int(j) < 22:
            out.setdefault(int(f), [None] * 22)[int(j)] = [float(x), float(y), float(z)]
    return out


def rot(axis, deg):
    a = math.radians(deg)
    c, s = math.cos(a), math.sin(a)
    if axis == "X":
        return [[1, 0, 0], [0, c, -s], [0, s, c]]
    if axis == "Y":
        return [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    return [[c, -s, 0], [s, c, 0], [0, 0, 1]]


def mm(A, B):
    return [[sum(A[i][k] * B[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def mv(A, v):
    return [sum(A[i][k] * v[k] for k in range(3)) for i in range(3)]


def read_bvh(path):
    """joint name -> list of world positions per frame."""
    text = open(path).read()
    head, motion = text.split("MOTION")
    joints, stack, last = [], [], None
    for tok in re.finditer(r"(ROOT|JOINT)\s+(\S+)|End Site|OFFSET\s+(\S+)\s+(\S+)\s+(\S+)|CHANNELS[ \t]+(\d+)((?:[ \t]+\w+)+)|\{|\}", head):
        g = tok.group(0)
        if tok.group(1):
            joints.append({"name": tok.group(2), "parent": stack[-1] if stack else -1, "channels": []})
            last = len(joints) - 1
        elif g == "End Site":
            last = None
        elif g == "{":
            stack.append(last)
        elif g == "}":
            stack.pop()
        elif tok.group(3) and last is not None and "offset" not in joints[last]:
            joints[last]["offset"] = [float(tok.group(3)), float(tok.group(4)), float(tok.group(5))]
        elif tok.group(6):
            joints[last]["channels"] = tok.group(7).split()
    lines = [l for l in motion.strip().split("\n")[2:] if l.strip()]
    pos = {j["name"]: [] for j in joints}
    for line in lines:
        v = [float(x) for x in line.split()]
        k = 0
        G, P = [], []
        for j in joints:
            R = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
            t = list(j["offset"])
            for ch in j["channels"]:
                if ch.endswith("position"):
                    t["XYZ".index(ch[0])] = v[k]
                else:
                    R = mm(R, rot(ch[0], v[k]))
                k += 1
            if j["parent"] < 0:
                G.append(R)
                P.append(t)
            else:
                p = j["parent"]
                G.append(mm(G[p], R))
                o = mv(G[p], j["offset"])
                P.append([P[p][i] + o[i] for i in range(3)])
        for j, p in zip(joints, P):
            pos[j["name"]].append(p)
    return pos


def dist(a, b):
    return math.sqrt(sum((a[i] - b[i]) ** 2 for i in range(3)))


def metrics(pred, gt, contact):
    slide, n_s, err, n_e = 0.0, 0, 0.0, 0
    for f in range(len(gt)):
        if pred[f] is None:
            continue
        for j in range(22):
            a = [pred[f][j][i] - pred[f][0][i] for i in range(3)]
            b = [gt[f][j][i] - gt[f][0][i] for i in range(3)]
            err += dist(a, b)
            n_e += 1
        if f == 0 or pred[f - 1] is None:
            continue
        for j in FEET:
            if contact[f][j]:
                slide += dist(pred[f][j], pred[f - 1][j])
                n_s += 1
    return 1000 * slide / max(n_s, 1), 1000 * err / max(n_e, 1), n_s


def main():
    gt_dir, out_dir = sys.argv[1], sys.argv[2]
    gt = read_gt(gt_dir + "/gt_joints.csv")
    # (track_eval's camera is level: height is −y; a foot joint is in contact within 3 cm of its
    # lowest height over the clip, in both frames of the pair)
    contact = [[False] * 22 for _ in gt]
    for j in FEET:
        floor = max(gt[f][j][1] for f in range(len(gt)))
        for f in range(1, len(gt)):
            contact[f][j] = gt[f][j][1] > floor - 0.03 and gt[f - 1][j][1] > floor - 0.03
    csv = read_csv(out_dir + "/joints.csv")
    pred_csv = [csv.get(f) for f in range(len(gt))]
    W = json.load(open(out_dir + "/world.json"))["camera_to_world"]
    R = [W["R"][0:3], W["R"][3:6], W["R"][6:9]]
    t = W["t"]
    bvh = read_bvh(out_dir + "/motion.bvh")
    scale = 1.0
    if "cm" in sys.argv:
        scale = 0.01
    pred_bvh = []
    for f in range(len(gt)):
        row = []
        for j in range(22):
            w = [c * scale for c in bvh[BODY_MIXAMO[j]][f]]
            d = [w[i] - t[i] for i in range(3)]
            row.append([sum(R[k][i] * d[k] for k in range(3)) for i in range(3)])  # Rᵀ (w − t)
        pred_bvh.append(row if pred_csv[f] is not None else None)
    s_gt, _, _ = metrics(gt, gt, contact)
    s_csv, e_csv, n = metrics(pred_csv, gt, contact)
    s_bvh, e_bvh, _ = metrics(pred_bvh, gt, contact)
    print("RESULT sliding_csv=%.2f sliding_bvh=%.2f gt_sliding=%.2f mpjpe_csv=%.2f mpjpe_bvh=%.2f contacts=%d frames=%d" %
          (s_csv, s_bvh, s_gt, e_csv, e_bvh, n, len(gt)))


if __name__ == "__main__":
    main()
