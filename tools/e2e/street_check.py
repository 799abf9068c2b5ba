#!/usr/bin/env python3
"""tools/e2e/street_check.py JOINTS_CSV — plausibility on real footage (docs/e2e.md): from an mtc
capture's joints.csv (frame,time,joint,name,x,y,z,u,v; camera frame metres, image px), counts the
frames with a person, those whose fitted torso is upside down in the image (neck projected below
the pelvis: the people of a street scene stand upright), and the pelvis speed between consecutive
frames that both have a person (m/s, from the time column); prints one summary line."""
import sys

rows = {}
with open(sys.argv[1]) as f:
    head = f.readline()
    if not head.startswith("frame,"):
        sys.exit("street_check.py: %s: not a joints.csv" % sys.argv[1])
    for line in f:
        p = line.rstrip("\n").split(",")
        fr, t, j = int(p[0]), float(p[1]), int(p[2])
        if j not in (0, 12):
            continue
        x, y, z = float(p[4]), float(p[5]), float(p[6])
        u, v = (float(p[7]), float(p[8])) if len(p) > 8 and p[7] not in ("", "nan") else (float("nan"),) * 2
        rows.setdefault(fr, {"t": t})[j] = (x, y, z, u, v)
frames = sorted(rows)
upside = [f for f in frames if 0 in rows[f] and 12 in rows[f] and rows[f][12][4] > rows[f][0][4]]
speeds = []
for a, b in zip(frames, frames[1:]):
    if b != a + 1 or 0 not in rows[a] or 0 not in rows[b]:
        continue
    dt = rows[b]["t"] - rows[a]["t"]
    if dt <= 0:
        continue
    d = sum((rows[b][0][k] - rows[a][0][k]) ** 2 for k in range(3)) ** 0.5
    speeds.append((d / dt, a, b))
speeds.sort(reverse=True)
fast = [s for s in speeds if s[0] > 10]
print("%s: %d frames with a person; upside-down torso: %d; root speed > 10 m/s: %d of %d consecutive pairs; max %.1f m/s%s"
      % (sys.argv[1], len(frames), len(upside), len(fast), len(speeds), speeds[0][0] if speeds else 0,
         (" (frames %d-%d)" % (speeds[0][1], speeds[0][2])) if speeds else ""))
