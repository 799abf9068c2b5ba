#!/usr/bin/env bash
# Front view of a captured body: takes the first frame of an `mtc capture --obj` output folder
# (obj/frame_000000.obj, camera frame: metres, x right, y down, z forward; params.jsonl for the
# global rotation θ_0), turns the mesh back to the model frame (diag(1, -1, -1), then θ_0⁻¹ about
# the vertex centroid) so the person faces the camera upright, and renders it with Blender's
# Workbench engine (flat studio light) into PNG: the chest and hips seen square on.
#   usage: tools/render_capture_front.sh CAPTURE_DIR OUT.png     (needs blender)
set -euo pipefail
DIR=${1:?usage: render_capture_front.sh CAPTURE_DIR OUT.png}
OUT=${2:?usage: render_capture_front.sh CAPTURE_DIR OUT.png}
command -v blender >/dev/null || { echo "render_capture_front.sh: blender not installed (apt-get install blender)" >&2; exit 1; }
[ -f "$DIR/obj/frame_000000.obj" ] || { echo "render_capture_front.sh: $DIR/obj/frame_000000.obj: missing (run mtc capture --obj)" >&2; exit 1; }
OBJ=$(cd "$(dirname "$DIR/obj/frame_000000.obj")" && pwd)/frame_000000.obj
PAR=$(cd "$DIR" && pwd)/params.jsonl
case "$OUT" in /*) ;; *) OUT=$PWD/$OUT ;; esac
blender -b --factory-startup --python-expr "
import bpy, bmesh, json, math, mathutils
bpy.ops.wm.read_factory_settings(use_empty=True)
d = json.loads(open('$PAR').readline())
w = mathutils.Vector(d['theta'][0])
R = mathutils.Matrix.Rotation(w.length, 3, w.normalized()) if w.length > 1e-12 else mathutils.Matrix.Identity(3)
vs, fs = [], []
for line in open('$OBJ'):
    if line.startswith('v '):
        x, y, z = map(float, line.split()[1:4]); vs.append(mathutils.Vector((x, -y, -z)))
    elif line.startswith('f '):
        fs.append([int(t.split('/')[0]) - 1 for t in line.split()[1:]])
c = sum(vs, mathutils.Vector()) / len(vs)
Rt = R.transposed()
# Model frame (Y up, facing +Z) -> Blender (Z up, facing -Y): (x, y, z) -> (x, -z, y).
vb = []
for v in vs:
    p = Rt @ (v - c); vb.append((p.x, -p.z, p.y))
me = bpy.data.meshes.new('body'); me.from_pydata(vb, [], fs); me.update()
for p in me.polygons: p.use_smooth = True
obj = bpy.data.objects.new('body', me)
scn = bpy.context.scene; scn.collection.objects.link(obj)
zmin = min(v[2] for v in vb); zmax = max(v[2] for v in vb)
scn.render.engine = 'BLENDER_WORKBENCH'
scn.display.shading.light = 'STUDIO'
scn.display.shading.color_type = 'SINGLE'
scn.display.shading.single_color = (0.8, 0.62, 0.52)
scn.render.resolution_x = 480; scn.render.resolution_y = 640
cam = bpy.data.objects.new('cam', bpy.data.cameras.new('cam')); scn.collection.objects.link(cam); scn.camera = cam
cam.data.type = 'ORTHO'; cam.data.ortho_scale = 1.15 * (zmax - zmin)
cam.location = (0, -5, 0.5 * (zmin + zmax)); cam.rotation_euler = (math.radians(90), 0, 0)
scn.render.filepath = '$OUT'
bpy.ops.render.render(write_still=True)
" > /dev/null
echo "wrote $OUT"
