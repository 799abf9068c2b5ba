#!/usr/bin/env python3
"""tools/e2e/tilt_report.py CLIPS_TXT DUMP [SYSTEM ...] — the whole-body tilt of each system on
the rendered benchmark, per clip and per elevation bin, from the per-joint dump of `e2e score`
(E2E_DUMP=FILE, tools/e2e/README.md) and the clip table `e2e gen` writes (clips.txt).

Per found frame, over the 12 common joints (camera frame: x right, y down, z forward, metres):
  pitch   the torso's (mid-hip -> mid-shoulder) angle about the camera x axis, atan2(z, -y), degrees;
          error = prediction - truth (> 0: the prediction leans its top further away than the truth)
  roll    the same about the camera z axis, atan2(x, -y)
  MPJPE-DA  mm, depth-aligned (the prediction scaled along the camera rays so its root has the
          truth's depth; tools/e2e/metrics.h), then root-aligned; root = mid-hip. Systems in their
          own hip-centred frame (world landmarks) are root-aligned only.
  rotxy   MPJPE-DA after the best rotation about the camera x and y axes through the root (3 deg
          grid, +-45 deg): the part of the error a whole-body tilt explains.
Systems default to body_world, mtc_s2, mtc_s3. Standard library only.
"""
import math
import sys


def read_clips(path):
    el = {}
    for line in open(path):
        f = line.split()
        if len(f) < 7:
            continue
        for tok in f:
            if tok.startswith("el="):
                el[f[0]] = float(tok[3:])
    return el


def read_dump(path):
    rows = {}
    for line in open(path):
        f = line.split()
        if len(f) < 7 + 36:
            continue
        clip, frame, part, system, found = f[0], int(f[1]), f[2], f[3], int(f[4])
        X = [float(v) for v in f[7:7 + 36]]
        J = [X[3 * j:3 * j + 3] for j in range(12)]
        rows[(clip, frame, system)] = (part, found, J)
    return rows


def mid(a, b):
    return [(a[i] + b[i]) / 2 for i in range(3)]


def sub(a, b):
    return [a[i] - b[i] for i in range(3)]


def angles(J):
    up = sub(mid(J[0], J[1]), mid(J[6], J[7]))
    return math.degrees(math.atan2(up[2], -up[1])), math.degrees(math.atan2(up[0], -up[1]))


def aligned(P, G, camera_frame):
    rp, rg = mid(P[6], P[7]), mid(G[6], G[7])
    s = rg[2] / rp[2] if camera_frame and rp[2] > 1e-6 else 1.0
    return [sub([v * s for v in p], [v * s for v in rp]) for p in P], [sub(g, rg) for g in G]


def mpjpe(P, G):
    return 1000 * sum(math.dist(p, g) for p, g in zip(P, G)) / len(P)


def rot_xy(P, ax, ay):
    cx, sx, cy, sy = math.cos(ax), math.sin(ax), math.cos(ay), math.sin(ay)
    out = []
    for x, y, z in P:
        y, z = cx * y - sx * z, sx * y + cx * z
        x, z = cy * x + sy * z, -sy * x + cy * z
        out.append([x, y, z])
    return out


def best_rot(P, G):
    best = mpjpe(P, G)
    for i in range(-15, 16):
        for k in range(-15, 16):
            best = min(best, mpjpe(rot_xy(P, math.radians(3 * i), math.radians(3 * k)), G))
    return best


def bin_of(el):
    return "el <15" if el < 15 else "el 15-30" if el < 30 else "el >=30"


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    el = read_clips(sys.argv[1])
    rows = read_dump(sys.argv[2])
    systems = sys.argv[3:] or ["body_world", "mtc_s2", "mtc_s3"]
    stats = {}
    for (clip, frame, system), (part, found, J) in sorted(rows.items()):
        if system not in systems or not found or (clip, frame, "gt") not in rows:
            continue
        G = rows[(clip, frame, "gt")][2]
        pp, pr = angles(J)
        gp, gr = angles(G)
        P, Gr = aligned(J, G, system.startswith("mtc"))
        e, er = mpjpe(P, Gr), best_rot(P, Gr)
        for key in [(part, system, clip), (part, system, bin_of(el.get(clip, 0))), (part, system, "all")]:
            s = stats.setdefault(key, [0, 0.0, 0.0, 0.0, 0.0, 0.0])
            s[0] += 1
            s[1] += pp - gp
            s[2] += abs(pp - gp)
            s[3] += pr - gr
            s[4] += e
            s[5] += er
    print("%-8s %-10s %-9s %5s %3s %8s %8s %7s %8s %7s" %
          ("part", "system", "group", "el", "n", "pitch", "|pitch|", "roll", "MPJPE-DA", "rotxy"))
    for (part, system, g), s in sorted(stats.items()):
        n = s[0]
        e = "%5.0f" % el[g] if g in el else "    -"
        print("%-8s %-10s %-9s %s %3d %8.1f %8.1f %7.1f %8.1f %7.1f" %
              (part, system, g, e, n, s[1] / n, s[2] / n, s[3] / n, s[4] / n, s[5] / n))


if __name__ == "__main__":
    main()
