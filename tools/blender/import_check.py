# tools/blender/import_check.py — imports a BVH or glTF file into an empty Blender scene and
# prints what arrived, one "MTC file=F key=value ..." line per file, for tests/test_io.cpp. Run:
#   blender -b --factory-startup --python tools/blender/import_check.py -- FILE...
# Debian's Blender 3.4 BVH importer opens files with mode 'rU', which Python 3.11 refuses; the
# wrapper below drops the 'U'. Its glTF importer uses numpy's `np.bool`, which
# Debian's numpy 1.24 removed; the alias is put back before importing.
import builtins
import sys

import bpy
import numpy

if not hasattr(numpy, "bool"):
    numpy.bool = bool

_open = builtins.open


def _open_without_u(file, mode="r", *args, **kwargs):
    return _open(file, mode.replace("U", ""), *args, **kwargs)


builtins.open = _open_without_u


def report(path):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    if path.endswith(".bvh"):
        bpy.ops.import_anim.bvh(filepath=path)
    else:
        bpy.ops.import_scene.gltf(filepath=path)
    arms = [o for o in bpy.context.scene.objects if o.type == "ARMATURE"]
    meshes = [o for o in bpy.context.scene.objects if o.type == "MESH"]
    bones = len(arms[0].data.bones) if arms else 0
    # frames: keyed frame count of the longest action; seconds: its span at the scene frame rate
    # (the glTF importer keys at t * scene fps, so seconds is what to compare for it).
    frames = 0
    span = 0.0
    fps = bpy.context.scene.render.fps / bpy.context.scene.render.fps_base
    for a in bpy.data.actions:
        lo, hi = a.frame_range
        frames = max(frames, int(round(hi - lo)) + 1)
        span = max(span, (hi - lo) / fps)
    verts = sum(len(m.data.vertices) for m in meshes)
    keys = sum(len(m.data.shape_keys.key_blocks) - 1 for m in meshes if m.data.shape_keys)
    groups = sum(len(m.vertex_groups) for m in meshes)
    print("MTC file=%s bones=%d frames=%d seconds=%.5f meshes=%d verts=%d shapekeys=%d vgroups=%d actions=%d" %
          (path, bones, frames, span, len(meshes), verts, keys, groups, len(bpy.data.actions)))


for p in sys.argv[sys.argv.index("--") + 1:]:
    report(p)
