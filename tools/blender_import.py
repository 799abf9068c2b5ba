# tools/blender_import.py — imports mtc capture's motion.bvh and motion.glb into Blender headless and
# prints what Blender sees (tests/test_capture.cpp reads the two lines):
#   blender -b --factory-startup --python tools/blender_import.py -- motion.bvh motion.glb
# Workarounds for Debian's Blender 3.4 on Python 3.11 / numpy >= 1.24: its BVH importer
# opens files with mode "rU", its glTF add-on uses numpy.bool.
import bpy, builtins, sys
import numpy
if not hasattr(numpy, "bool"): numpy.bool = bool  # Blender 3.4 glTF add-on vs numpy >= 1.24
_open = builtins.open
def _o(f, mode='r', *a, **k):
    return _open(f, mode.replace('U', ''), *a, **k)
builtins.open = _o
argv = sys.argv[sys.argv.index('--') + 1:]
bvh, glb = argv
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_anim.bvh(filepath=bvh)
arm = [o for o in bpy.data.objects if o.type == 'ARMATURE'][0]
act = arm.animation_data.action
print('BVH bones', len(arm.data.bones), 'frames', int(act.frame_range[1] - act.frame_range[0] + 1))
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=glb)
arms = [o for o in bpy.data.objects if o.type == 'ARMATURE']
meshes = [o for o in bpy.data.objects if o.type == 'MESH']
keys = meshes[0].data.shape_keys
print('GLB bones', len(arms[0].data.bones), 'meshes', len(meshes), 'verts', len(meshes[0].data.vertices), 'shapekeys', len(keys.key_blocks) - 1 if keys else 0, 'actions', len(bpy.data.actions))
