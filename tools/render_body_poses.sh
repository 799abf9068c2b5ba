#!/usr/bin/env bash
# Skinning check of the body model: poses it with `mtc model-pose` for each pose file (default
# tools/body_poses/*.txt and tools/body_pose_demo.txt), imports every OBJ into Debian's Blender
# headless and renders it with the Workbench engine (flat studio light, shows ledges/specks
# plainly) from the front, the three-quarter side and a torso close-up, the face and the left hand:
#   build/body_renders/<pose>_{front,side,close,face,hand}.png
# and, with ImageMagick's montage and the default poses, build/body_renders/model_renders.png: the
# strip docs/model.md shows (arm raised, knee bent, the demo pose, left fist, an expression, the
# sex axis at its female and male ends, torso close-ups).
#   usage: tools/render_body_poses.sh [POSE.txt ...]    (needs build/mtc, models/body.mtcmodel, blender)
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-build/body_renders}
MODEL=${MODEL:-models/body.mtcmodel}
command -v blender >/dev/null || { echo "render_body_poses.sh: blender not installed (apt-get install blender)" >&2; exit 1; }
mkdir -p "$OUT"
if [ $# -eq 0 ]; then set -- tools/body_poses/*.txt tools/body_pose_demo.txt; fi
objs=()
for p in "$@"; do
  n=$(basename "$p" .txt)
  build/mtc model-pose --model "$MODEL" --theta "$p" -o "$OUT/$n.obj" >/dev/null
  objs+=("$OUT/$n.obj")
done
blender -b --factory-startup --python-expr "
import bpy, math, os
paths = '''${objs[*]}'''.split()
bpy.ops.wm.read_factory_settings(use_empty=True)
scn = bpy.context.scene
scn.render.engine = 'BLENDER_WORKBENCH'
scn.display.shading.light = 'STUDIO'
scn.display.shading.color_type = 'SINGLE'
scn.display.shading.single_color = (0.8, 0.62, 0.52)
scn.display.shading.show_cavity = False
scn.render.resolution_x = 480; scn.render.resolution_y = 640
cam = bpy.data.objects.new('cam', bpy.data.cameras.new('cam')); scn.collection.objects.link(cam); scn.camera = cam
cam.data.lens = 50
for path in paths:
    for o in list(scn.collection.objects):
        if o.type == 'MESH': bpy.data.objects.remove(o)
    if hasattr(bpy.ops.wm, 'obj_import'):
        bpy.ops.wm.obj_import(filepath=path, forward_axis='NEGATIVE_Z', up_axis='Y')
    else:
        bpy.ops.import_scene.obj(filepath=path, axis_forward='-Z', axis_up='Y')
    obj = bpy.context.selected_objects[0]
    for p in obj.data.polygons: p.use_smooth = True
    base = os.path.splitext(path)[0]
    # Blender is Z up: the OBJ's Y-up model arrives standing on z = 0, facing -Y.
    for name, ang, d, h, lens in (('front', 0.0, 5.0, 0.95, 50), ('side', 55.0, 5.0, 0.95, 50), ('close', 25.0, 1.9, 1.05, 50)):
        a = math.radians(ang)
        cam.location = (d * math.sin(a), -d * math.cos(a), h)
        cam.rotation_euler = (math.radians(90), 0, a)
        cam.data.lens = lens
        scn.render.filepath = base + '_' + name + '.png'
        bpy.ops.render.render(write_still=True)
    # Close-up of the face: the centre of the vertices above the chin line (Blender z up).
    zt = max((obj.matrix_world @ v.co).z for v in obj.data.vertices)
    fv = [obj.matrix_world @ v.co for v in obj.data.vertices if (obj.matrix_world @ v.co).z > zt - 0.24]
    c = sum((v for v in fv), fv[0] * 0) / len(fv)
    cam.location = (c.x + 0.12, c.y - 0.6, c.z)
    cam.rotation_euler = (math.radians(90), 0, math.radians(11))
    scn.render.filepath = base + '_face.png'
    bpy.ops.render.render(write_still=True)
    # Close-up of the left hand (the person's left = +X): its bounding box centre, seen from the front.
    hv = [obj.matrix_world @ v.co for v in obj.data.vertices if (obj.matrix_world @ v.co).x > 0.5]
    if hv:
        c = sum((v for v in hv), hv[0] * 0) / len(hv)
        hv = [v for v in hv if v.z < c.z]  # the hand end (lower half of that box)
        c = sum((v for v in hv), hv[0] * 0) / len(hv)
        cam.location = (c.x + 0.25, c.y - 0.35, c.z)
        cam.rotation_euler = (math.radians(90), 0, math.radians(35))
        scn.render.filepath = base + '_hand.png'
        bpy.ops.render.render(write_still=True)
" 2>&1 | grep -E "^Saved|Error|error" | sed 's/^/  /' || true
R=$OUT
strip=("$R/arm_raised_close.png" "$R/knee_bent_close.png" "$R/body_pose_demo_close.png" "$R/fist_hand.png"
       "$R/expression_face.png" "$R/sex_female_close.png" "$R/sex_male_close.png")
if command -v montage >/dev/null && ls "${strip[@]}" >/dev/null 2>&1; then
  montage "${strip[@]}" -tile 7x1 -geometry 200x267+1+0 -background white "$R/model_renders.png"
  echo "render_body_poses.sh: wrote $R/model_renders.png (docs/model_renders.png)"
fi
