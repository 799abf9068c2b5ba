#!/usr/bin/env bash
# Visual check of the body model: poses it with `mtc model-pose` (tools/body_pose_demo.txt or
# POSE=file), imports the OBJ into Debian's Blender headless and renders front and three-quarter
# views with Cycles on the CPU into build/body_render_{front,side}.png.
#   usage: tools/render_body_blender.sh        (needs build/mtc, models/body.mtcmodel, blender)
set -euo pipefail
cd "$(dirname "$0")/.."
POSE=${POSE:-tools/body_pose_demo.txt}
OUT=${OUT:-build}
command -v blender >/dev/null || { echo "render_body_blender.sh: blender not installed (apt-get install blender)" >&2; exit 1; }
mkdir -p "$OUT"
build/mtc model-pose --theta "$POSE" -o "$OUT/body_posed.obj"
blender -b --factory-startup --python-expr "
import bpy, math, sys
bpy.ops.wm.read_factory_settings(use_empty=True)
path = '$OUT/body_posed.obj'
if hasattr(bpy.ops.wm, 'obj_import'):
    bpy.ops.wm.obj_import(filepath=path, forward_axis='NEGATIVE_Z', up_axis='Y')
else:
    bpy.ops.import_scene.obj(filepath=path, axis_forward='-Z', axis_up='Y')
obj = bpy.context.selected_objects[0]
mat = bpy.data.materials.new('skin'); mat.use_nodes = True
mat.node_tree.nodes['Principled BSDF'].inputs['Base Color'].default_value = (0.8, 0.6, 0.5, 1)
obj.data.materials.append(mat)
for p in obj.data.polygons: p.use_smooth = True
scn = bpy.context.scene
scn.render.engine = 'CYCLES'; scn.cycles.device = 'CPU'; scn.cycles.samples = 16; scn.cycles.use_denoising = False
scn.render.resolution_x = 480; scn.render.resolution_y = 640
world = bpy.data.worlds.new('w'); scn.world = world; world.use_nodes = True
world.node_tree.nodes['Background'].inputs['Strength'].default_value = 0.6
sun = bpy.data.objects.new('sun', bpy.data.lights.new('sun', 'SUN')); scn.collection.objects.link(sun)
sun.data.energy = 3; sun.rotation_euler = (math.radians(50), 0, math.radians(30))
cam = bpy.data.objects.new('cam', bpy.data.cameras.new('cam')); scn.collection.objects.link(cam); scn.camera = cam
cam.data.lens = 50
for name, ang in (('front', 0.0), ('side', 55.0)):
    a = math.radians(ang); d = 5.0
    # Blender is Z up: the OBJ's Y-up model arrives standing on z = 0, facing -Y.
    cam.location = (d * math.sin(a), -d * math.cos(a), 0.95)
    cam.rotation_euler = (math.radians(90), 0, a)
    scn.render.filepath = '$OUT/body_render_' + name + '.png'
    bpy.ops.render.render(write_still=True)
" 2>&1 | grep -E "Saved|Error|error" || true
ls -la "$OUT"/body_render_front.png "$OUT"/body_render_side.png
