#!/usr/bin/env python3
"""tools/e2e/street_check.py JOINTS_CSV — plausibility on real footage (docs/e2e.md): from an mtc
capture's joints.csv (frame,time,[person_id,]joint,name,x,y,z,u,v[,contact]; camera frame metres,
image px), counts, for each person id (one id, -1, when the file has no person_id column), the
frames with that person, those whose fitted torso is upside down in the image (neck projected
below the pelvis: the people of a street scene stand upright), and the pelvis speed between
consecutive frames that both hold the same person (m/s, from the time column); prints one summary
line over all people and, with --per-person, one line per id."""
import sys

args = [a for a in sys.argv[1:] if not a.startswith("--")]
per_person = "--per-person" in sys.argv[1:]
if len(args) != 1:
    sys.exit("usage: street_check.py JOINTS_CSV [--per-person]")
path = args[0]
rows = {}  # (person, frame) -> {"t": time, joint: (x, y, z, u, v)}
with open(path) as f:
    head = f.readline().rstrip("\n").split(",")
    if not head or head[0] != "frame":
        sys.exit("street_check.py: %s: not a joints.csv" % path)
    col = {name: i for i, name in enumerate(head)}
    for name in ("time", "joint", "x", "y", "z"):
        if name not in col:
            sys.exit("street_check.py: %s: no '%s' column" % (path, name))
    pc = col.get("person_id")
    for line in f:
        p = line.rstrip("\n").split(",")
        j = int(p[col["joint"]])
        if j not in (0, 12):
            continue
        who = int(p[pc]) if pc is not None else -1
        fr, t = int(p[0]), float(p[col["time"]])
        x, y, z = (float(p[col[k]]) for k in ("x", "y", "z"))
        uv = (p[col["u"]], p[col["v"]]) if "v" in col and len(p) > col["v"] else ("", "")
        u, v = (float(uv[0]), float(uv[1])) if "" not in uv and "nan" not in uv else (float("nan"),) * 2
        rows.setdefault((who, fr), {"t": t})[j] = (x, y, z, u, v)

people = sorted({w for w, _ in rows})
total = {"frames": 0, "upside": 0, "pairs": 0, "fast": 0, "max": (0.0, -1, -1, -1)}
lines = []
for w in people:
    frames = sorted(fr for who, fr in rows if who == w)
    r = {fr: rows[(w, fr)] for fr in frames}
    upside = [fr for fr in frames if 0 in r[fr] and 12 in r[fr] and r[fr][12][4] > r[fr][0][4]]
    speeds = []
    for a, b in zip(frames, frames[1:]):
        if b != a + 1 or 0 not in r[a] or 0 not in r[b]:
            continue
        dt = r[b]["t"] - r[a]["t"]
        if dt <= 0:
            continue
        d = sum((r[b][0][k] - r[a][0][k]) ** 2 for k in range(3)) ** 0.5
        speeds.append((d / dt, a, b))
    fast = [s for s in speeds if s[0] > 10]
    top = max(speeds) if speeds else (0.0, -1, -1)
    total["frames"] += len(frames)
    total["upside"] += len(upside)
    total["pairs"] += len(speeds)
    total["fast"] += len(fast)
    if top[0] > total["max"][0]:
        total["max"] = (top[0], top[1], top[2], w)
    lines.append("  person %d: %d frames; upside-down torso: %d; root speed > 10 m/s: %d of %d pairs; max %.1f m/s"
                 % (w, len(frames), len(upside), len(fast), len(speeds), top[0]))
m = total["max"]
print("%s: %d people, %d person-frames; upside-down torso: %d; root speed > 10 m/s: %d of %d consecutive pairs; max %.1f m/s%s"
      % (path, len(people), total["frames"], total["upside"], total["fast"], total["pairs"], m[0],
         (" (person %d, frames %d-%d)" % (m[3], m[1], m[2])) if m[1] >= 0 else ""))
if per_person:
    print("\n".join(lines))
