#!/usr/bin/env python3
"""tools/e2e/compare.py A.json B.json [SYSTEM ...] — two `e2e score --per-frame --json` runs of the
same frames (e.g. two body nets, two weight settings) compared on the frames both find.

Each run's own mean over the frames it finds, and both means over the frames found in both runs
(the same frames: a difference there is the setting's, not the frame set's). Per system (default
mtc_s2 mtc_s3): found frames, MPJPE-DA and PA-MPJPE (mm), overall and per clip on the common
frames. Units: mm; frames counted per run.
"""
import json
import sys


def load(path):
    d = json.load(open(path))
    return {(f["clip"], f["frame"]): f for f in d["per_frame"]}


def mean(v):
    return sum(v) / len(v) if v else float("nan")


def main():
    if len(sys.argv) < 3:
        sys.exit("usage: compare.py A.json B.json [SYSTEM ...]")
    a, b = load(sys.argv[1]), load(sys.argv[2])
    systems = sys.argv[3:] or ["mtc_s2", "mtc_s3"]
    keys = sorted(set(a) & set(b))
    print(f"A = {sys.argv[1]}\nB = {sys.argv[2]}\n{len(keys)} frames in both runs")
    for s in systems:
        def found(run, k):
            return run[k].get(s, {}).get("found", False) and run[k][s].get("mpjpe_da_mm") is not None
        fa = [k for k in keys if found(a, k)]
        fb = [k for k in keys if found(b, k)]
        both = [k for k in keys if found(a, k) and found(b, k)]
        print(f"{s}: found A {len(fa)}, B {len(fb)}, both {len(both)}")
        for name, run, fr in (("A own", a, fa), ("B own", b, fb)):
            print(f"  {name:6s} MPJPE-DA {mean([run[k][s]['mpjpe_da_mm'] for k in fr]):6.1f}  "
                  f"PA-MPJPE {mean([run[k][s]['pa_mpjpe_mm'] for k in fr]):6.1f}")
        for name, run in (("A both", a), ("B both", b)):
            print(f"  {name:6s} MPJPE-DA {mean([run[k][s]['mpjpe_da_mm'] for k in both]):6.1f}  "
                  f"PA-MPJPE {mean([run[k][s]['pa_mpjpe_mm'] for k in both]):6.1f}")
        clips = sorted({k[0] for k in keys})
        for c in clips:
            ck = [k for k in both if k[0] == c]
            na = sum(1 for k in fa if k[0] == c)
            nb = sum(1 for k in fb if k[0] == c)
            if not ck:
                print(f"    {c}: found A {na}, B {nb}, none in both")
                continue
            print(f"    {c}: found A {na}, B {nb}; both {len(ck)}: MPJPE-DA "
                  f"{mean([a[k][s]['mpjpe_da_mm'] for k in ck]):6.1f} -> {mean([b[k][s]['mpjpe_da_mm'] for k in ck]):6.1f}, "
                  f"PA {mean([a[k][s]['pa_mpjpe_mm'] for k in ck]):6.1f} -> {mean([b[k][s]['pa_mpjpe_mm'] for k in ck]):6.1f}")


if __name__ == "__main__":
    main()
