# tools/blender/glb_to_fbx.py — converts an mtc motion.glb to FBX with Blender's own exporter
# (bones, shape keys, the animation), and with --check re-imports the FBX and prints what
# survived, one "MTC ..." line per file:
#   blender -b --factory-startup --python tools/blender/glb_to_fbx.py -- motion.glb motion.fbx [--check]
# The scene's fps and frame range are set from the GLB's extras first (import_mtc.py), so the
# FBX carries the clip's rate and length. Units: metres (FBX unit scale 1 = 1 m via
# apply_unit_scale; Unity and Unreal read it at 1:1).
import os
import sys

import bpy

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import import_mtc  # noqa: E402  (the shims and the GLB import with fps and frame range)

args = sys.argv[sys.argv.index("--") + 1:]
glb, fbx = args[0], args[1]


def summary(tag, path):
    scene = bpy.context.scene
    arms = [o for o in scene.objects if o.type == "ARMATURE"]
    meshes = [o for o in scene.objects if o.type == "MESH"]
    keys = sum(len(m.data.shape_keys.key_blocks) - 1 for m in meshes if m.data.shape_keys)
    frames = 0
    for a in bpy.data.actions:
        if a.fcurves and any('pose.bones' in fc.data_path for fc in a.fcurves):
            frames = max(frames, int(round(a.frame_range[1] - a.frame_range[0])) + 1)
    print("MTC %s file=%s bones=%d meshes=%d shapekeys=%d frames=%d fps=%.3f" %
          (tag, os.path.basename(path), len(arms[0].data.bones) if arms else 0, len(meshes), keys, frames,
           scene.render.fps / scene.render.fps_base))


bpy.ops.wm.read_factory_settings(use_empty=True)
import_mtc.import_clip(glb)
summary("glb", glb)
bpy.ops.export_scene.fbx(filepath=fbx, use_selection=False, apply_unit_scale=True, add_leaf_bones=False,
                         bake_anim=True, bake_anim_use_all_actions=True, bake_anim_use_nla_strips=False, bake_anim_force_startend_keying=True,
                         use_mesh_modifiers=False)
if "--check" in args:
    fps = (bpy.context.scene.render.fps, bpy.context.scene.render.fps_base)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.context.scene.render.fps, bpy.context.scene.render.fps_base = fps
    bpy.ops.import_scene.fbx(filepath=fbx)
    summary("fbx", fbx)
