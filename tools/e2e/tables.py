#!/usr/bin/env python3
"""tools/e2e/tables.py E2E.json — the Markdown tables of docs/e2e.md "Results" and README "Accuracy",
printed from the JSON `e2e score --json` writes (make eval-e2e: build/e2e_out/e2e.json), so the
documents quote the run rather than a transcription of it.

Prints, in this order: the table per part (tuning, held-out) with every metric; the by-viewpoint
table (MPJPE-DA / PA-MPJPE in mm and the frames found); the README table (held-out with the tuning
part in brackets). Units: mm, mm/frame^2 (accel), px (2D); det% of the part's frames.
"""
import json
import sys

SYSTEMS = ["holistic", "body_world", "mtc_s2", "mtc_s3", "mtc_s3_sm"]
README_NAMES = {
    "holistic": "MediaPipe Holistic, world landmarks",
    "body_world": "BlazePose world landmarks in mtc's stage 1",
    "mtc_s2": "mtc, stages 1–2 per frame",
    "mtc_s3": "mtc, stages 1–3, causal (`--smooth 0`)",
    "mtc_s3_sm": "mtc, stages 1–3, smoothed (default in video)",
}
VIEW_GROUPS = ["az front", "az side", "az back", "el <15", "el 15-30", "el >=30", "dist <3m",
               "dist 3-5m", "dist >=5m", "occluded", "partial"]


def num(v, digits=0):
    if v is None:
        return "–"
    return f"{v:.{digits}f}"


def part_table(groups, part):
    g = groups[part]
    out = ["| system | det% | MPJPE-DA | MPJPE-RA | PA-MPJPE | PVE | accel | hand PA | 2D px | PCK@0.05 | expr |",
           "|---|---|---|---|---|---|---|---|---|---|---|"]
    for s in SYSTEMS:
        r = g[s]
        out.append(f"| {s} | {100 * r['detection']:.0f} | {num(r['mpjpe_da_mm'])} | {num(r['mpjpe_ra_mm'])} | "
                   f"{num(r['pa_mpjpe_mm'])} | {num(r['pve_mm'])} | {num(r['accel_mm_f2'])} | {num(r['hand_pa_mm'])} | "
                   f"{num(r['err2d_px'], 1)} | {num(r['pck05'], 2)} | {num(r['expr_mm'], 2)} |")
    return out


def cell(r):
    if not r or r["mpjpe_da_mm"] is None:
        return f"– ({100 * (r['detection'] if r else 0):.0f} %)"
    return f"{r['mpjpe_da_mm']:.0f} / {r['pa_mpjpe_mm']:.0f} ({100 * r['detection']:.0f} %)"


def view_table(groups):
    out = ["| group | frames | " + " | ".join(SYSTEMS) + " |", "|---|---|" + "---|" * len(SYSTEMS)]
    for part in ("tuning", "heldout"):
        for v in VIEW_GROUPS:
            key = f"{part}/{v}"
            if key not in groups:
                continue
            g = groups[key]
            out.append(f"| {key} | {g[SYSTEMS[0]]['frames']} | " + " | ".join(cell(g.get(s)) for s in SYSTEMS) + " |")
    return out


def readme_table(groups):
    out = ["| held-out (tuning) | MPJPE | PA-MPJPE | hand PA-MPJPE | accel mm/frame² | found |",
           "|---|---|---|---|---|---|"]
    h, t = groups["heldout"], groups["tuning"]
    for s in SYSTEMS:
        a, b = h[s], t[s]
        pair = lambda k: f"{num(a[k])} ({num(b[k])})"
        out.append(f"| {README_NAMES[s]} | {pair('mpjpe_da_mm')} | {pair('pa_mpjpe_mm')} | {pair('hand_pa_mm')} | "
                   f"{pair('accel_mm_f2')} | {100 * a['detection']:.0f} % ({100 * b['detection']:.0f} %) |")
    out.append("| target | ≤ 50 | ≤ 40 | ≤ 12 | ≤ 8 | |")
    return out


def main():
    if len(sys.argv) != 2:
        sys.exit("usage: tables.py E2E.json   (make eval-e2e writes build/e2e_out/e2e.json)")
    with open(sys.argv[1]) as f:
        d = json.load(f)
    groups = d["groups"]
    SYSTEMS[:] = [s for s in SYSTEMS if s in groups["tuning"]]  # mtc_s3_sm: absent with --smooth 0
    for part, title in (("tuning", "Tuning part"), ("heldout", "Held-out part")):
        n = groups[part][SYSTEMS[0]]["frames"]
        print(f"**{title} ({n} frames)**\n")
        print("\n".join(part_table(groups, part)) + "\n")
    print("**By condition** (MPJPE-DA / PA-MPJPE, mm; det%)\n")
    print("\n".join(view_table(groups)) + "\n")
    print("**README**\n")
    print("\n".join(readme_table(groups)))


if __name__ == "__main__":
    main()
