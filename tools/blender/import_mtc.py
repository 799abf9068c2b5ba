# tools/blender/import_mtc.py — the README's Blender import recipe as a script: imports
# DIR/motion.bvh (or a .bvh/.glb file) into the open scene with the scene's frame rate and
# frame range set to the clip's, metres at scale 1. Run in Blender's UI (Scripting tab) or:
#   blender --python tools/blender/import_mtc.py -- out/motion.bvh
#   blender -b --factory-startup --python tools/blender/import_mtc.py -- out/motion.glb --check
# --check prints one "MTC ..." line of what arrived (tests/test_anim.cpp reads it): frame range,
# fps, bone count, the lowest and highest bone head over the clip (metres, Blender Z up) and the
# mean hips-to-head direction's z component (1 = upright).
# Debian's Blender 3.4 needs two shims, applied below: its BVH importer opens files with mode
# 'rU' (refused by Python 3.11) and its glTF importer uses numpy's removed `np.bool`.
import builtins
import json
import os
import sys

import bpy
import numpy

if not hasattr(numpy, "bool"):
    numpy.bool = bool
_open = builtins.open
builtins.open = lambda file, mode="r", *a, **k: _open(file, mode.replace("U", ""), *a, **k)


def glb_extras(path):
    """fps and frame count that mtc writes into the GLB's animation extras."""
    with _open(path, "rb") as f:
        data = f.read()
    n = int.from_bytes(data[12:16], "little")
    js = json.loads(data[20:20 + n])
    for a in js.get("animations", []):
        ex = a.get("extras", {})
        if "fps" in ex:
            return float(ex["fps"]), int(ex["frames"])
    return None, None


def import_clip(path):
    scene = bpy.context.scene
    if path.endswith(".bvh"):
        # Scale 1: mtc's BVH is in metres (--bvh-units m, the default); the importer sets the
        # scene's fps and frame range from the file.
        bpy.ops.import_anim.bvh(filepath=path, global_scale=1.0, use_fps_scale=False,
                                update_scene_fps=True, update_scene_duration=True)
        # update_scene_duration only ever extends the scene: set the range to the clip
        a = bpy.context.object.animation_data.action
        scene.frame_start, scene.frame_end = int(a.frame_range[0]), int(a.frame_range[1])
    else:
        fps, frames = glb_extras(path)
        if fps:  # the glTF importer keys at t * scene fps: set the fps first
            scene.render.fps, scene.render.fps_base = round(fps), round(fps) / fps
        bpy.ops.import_scene.gltf(filepath=path)
        if frames:
            scene.frame_start, scene.frame_end = 1, frames
        for a in bpy.data.actions:  # keys start at t = 0 -> frame 0 in 3.4; shift to frame 1
            lo, hi = a.frame_range
            if frames and lo < 1:
                for fc in a.fcurves:
                    for kp in fc.keyframe_points:
                        kp.co.x += 1 - lo
                        kp.handle_left.x += 1 - lo
                        kp.handle_right.x += 1 - lo


def check(path):
    scene = bpy.context.scene
    arm = [o for o in scene.objects if o.type == "ARMATURE"][0]
    lo, hi, up, n = 1e9, -1e9, 0.0, 0
    names = {b.name for b in arm.pose.bones}
    hips = arm.pose.bones.get("Hips") or arm.pose.bones[0]
    head = arm.pose.bones.get("Head")
    for f in range(scene.frame_start, scene.frame_end + 1):
        scene.frame_set(f)
        for b in arm.pose.bones:
            z = (arm.matrix_world @ b.head).z
            lo, hi = min(lo, z), max(hi, z)
        if head:
            d = (arm.matrix_world @ head.head) - (arm.matrix_world @ hips.head)
            up += d.normalized().z
            n += 1
    keyed = 0
    for a in bpy.data.actions:
        keyed = max(keyed, int(round(a.frame_range[1] - a.frame_range[0])) + 1)
    print("MTC file=%s frame_start=%d frame_end=%d keyed=%d fps=%.4f bones=%d lowest=%.4f highest=%.4f upright=%.4f" %
          (os.path.basename(path), scene.frame_start, scene.frame_end, keyed,
           scene.render.fps / scene.render.fps_base, len(names), lo, hi, up / max(n, 1)))


args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv and __name__ == "__main__" else []
for p in [a for a in args if not a.startswith("--")]:
    if os.path.isdir(p):
        p = os.path.join(p, "motion.bvh")
    if "--check" in args:
        bpy.ops.wm.read_factory_settings(use_empty=True)
    import_clip(p)
    if "--check" in args:
        check(p)
