#!/usr/bin/env python3
# tools/retarget_check/rokoko_check.py — does a BVH's skeleton map fully in the Rokoko Blender
# add-on's bone auto-detection? Runs the add-on's matching rules (re-implemented here from its
# description, not its code) on the BVH's joint names against the detection lists transcribed
# in rokoko_bone_lists.txt (see that file for the source and what was transcribed).
#   python3 tools/retarget_check/rokoko_check.py motion.bvh [--expect mixamo|unity]
# Prints one line per joint (name -> detected key or "-") and a summary line
#   RESULT rokoko joints=N mapped=M unmapped=U wrong=W
# --expect checks each detected key against the key that joint should get (Mixamo/Unity names
# of mtc's skeleton, capture/retarget.h); the exit code is 1 when a joint that is not a fingertip
# End Site is unmapped or mapped to the wrong key.
#
# The rules (add-on core/detection_manager.py, "detect_retarget_bones" and
# "standardize_bone_name"):
#   - list entries are lower-cased; an entry with "\L" stands for four names, with \L replaced
#     by l, left (the left key) and r, right (the right key, "left" -> "right" in the key);
#   - a source bone's name is standardised: spaces, '-', '.' -> '_', runs of '_' collapsed, a few
#     rig prefixes dropped (Bip01_ -> Bip_, ValveBiped_, Character1_, ...), a "prefix:" dropped,
#     a trailing "S0" / "_Jnt" dropped, lower-cased;
#   - bones are visited in the armature's order (the BVH's depth-first order); each takes the
#     first key (in list order, "chest" skipped) not yet taken whose list holds its lower-cased
#     or standardised name, or whose own name equals it; "spine" keys may be taken many times
#     (the add-on then pairs source and target spines by position).
import re
import sys
from pathlib import Path

PREFIXES = [("_", ""), ("ValveBiped_", ""), ("Valvebiped_", ""), ("Bip1_", "Bip_"), ("Bip01_", "Bip_"),
            ("Bip001_", "Bip_"), ("Character1_", ""), ("HLP_", ""), ("JD_", ""), ("JU_", ""), ("Armature|", ""),
            ("Bone_", ""), ("C_", ""), ("Cf_S_", ""), ("Cf_J_", ""), ("G_", ""), ("Joint_", ""), ("DEF_", ""),
            ("CC_Base_", "")]


def standardize(name):
    n = name.replace(" ", "_").replace("-", "_").replace(".", "_")
    n = re.sub("_+", "_", n)
    for a, b in PREFIXES:
        if n.startswith(a):
            n = b + n[len(a):]
    parts = n.split("_")
    if len(parts) > 1 and parts[0].isdigit():
        n = parts[1]
    if ":" in n:
        n = "".join(n.split(":")[1:])
    if n.endswith("S0"):
        n = n[:-2]
    if n.endswith("_Jnt"):
        n = n[:-4]
    return n.lower()


def load_lists(path):
    """key -> list of lower-cased names, in file order; two-sided keys expanded."""
    lists = {}
    for line in Path(path).read_text().splitlines():
        if not line.strip() or line.startswith("#"):
            continue
        key, _, rest = line.partition(":")
        key = key.strip()
        vals = [v.strip() for v in rest.split("|") if v.strip()]
        if "left" not in key:
            lists[key] = [v.lower() for v in vals]
            continue
        left, right = [], []
        for v in vals:
            v = v.lower()
            if "\\l" not in v:
                continue
            for rep in ("l", "left", "r", "right"):
                (left if "l" in rep else right).append(v.replace("\\l", rep))
        lists[key] = left
        lists[key.replace("left", "right")] = right
    return lists


def bvh_joints(path):
    return [m.group(2) for m in re.finditer(r"^\s*(ROOT|JOINT)\s+(\S+)", Path(path).read_text(), re.M)]


def detect(names, lists):
    found, out = set(), []
    for name in names:
        std, key = standardize(name), ""
        for k, vals in lists.items():
            if k in found:
                continue
            if name.lower() in vals or std in vals or std == k.lower():
                key = k
                if k != "spine":
                    found.add(k)
                    break
        out.append((name, key))
    return out


# The key each mtc joint should get, by its Mixamo and Unity names (capture/retarget.h).
def expected_key(name):
    side = "left" if name.startswith("Left") else ("right" if name.startswith("Right") else "")
    base = name[len(side):] if side else name
    body = {"Hips": "hip", "Spine": "spine", "Spine1": "spine", "Spine2": "spine", "Chest": "spine",
            "UpperChest": "spine", "Neck": "neck", "Head": "head", "Shoulder": "Shoulder", "Arm": "UpperArm",
            "UpperArm": "UpperArm", "ForeArm": "LowerArm", "LowerArm": "LowerArm", "Hand": "Hand", "UpLeg": "UpLeg",
            "UpperLeg": "UpLeg", "Leg": "Leg", "LowerLeg": "Leg", "Foot": "Foot", "ToeBase": "Toe", "Toes": "Toe"}
    if base in body:
        k = body[base]
        return side + k if side else k
    m = re.match(r"(?:Hand)?(Thumb|Index|Middle|Ring|Pinky|Little)(\d|Proximal|Intermediate|Distal)$", base)
    if not m or not side:
        return None
    finger = "Little" if m.group(1) == "Pinky" else m.group(1)
    phal = {"1": "Proximal", "2": "Medial", "3": "Distal", "Proximal": "Proximal", "Intermediate": "Medial",
            "Distal": "Distal"}.get(m.group(2))
    return side + finger + phal if phal else None


def main(argv):
    if len(argv) < 2:
        print(__doc__ or "usage: rokoko_check.py FILE.bvh [--expect]", file=sys.stderr)
        return 2
    lists = load_lists(Path(__file__).with_name("rokoko_bone_lists.txt"))
    res = detect(bvh_joints(argv[1]), lists)
    expect = "--expect" in argv
    unmapped = wrong = 0
    for name, key in res:
        want = expected_key(name) if expect else None
        bad = ""
        if not key:
            unmapped += 1
            bad = "  UNMAPPED"
        elif expect and want and key != want:
            wrong += 1
            bad = "  WRONG (expected %s)" % want
        print("%-28s -> %s%s" % (name, key or "-", bad))
    print("RESULT rokoko joints=%d mapped=%d unmapped=%d wrong=%d" % (len(res), len(res) - unmapped, unmapped, wrong))
    return 1 if (unmapped or wrong) else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
