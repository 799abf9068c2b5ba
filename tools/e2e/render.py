# tools/e2e/render.py — renders one clip of the e2e benchmark with Blender's Cycles on the CPU.
#   blender -b --factory-startup --python tools/e2e/render.py -- MESH.bin CLIP_DIR BACKGROUND OUT_DIR [SAMPLES]
# Reads MESH.bin (topology, corner UVs, clothing part per triangle) and CLIP_DIR/{verts.bin,
# scene.json} written by `e2e gen` (formats: tools/e2e/README.md) and writes OUT_DIR/frame_NNNN.jpg.
# Coordinates: Blender's, with the camera at the origin looking along -z, y up (the camera frame of
# the ground truth with y and z negated), so the mesh needs no transform. The person is rendered
# over a transparent film with a shadow-catching floor, then laid over the background photo
# (scaled to cover the frame) in the compositor. Materials: skin tone, shirt (plain, stripes,
# checks or noise on the UVs), trousers or shorts, shoes, hair; lights: sun and sky, or indoor
# area lights, as scene.json says. The seed is fixed, so a rerender gives the same pixels for the
# same Blender build and thread count; the ground truth never depends on the render.
import json
import math
import os
import sys

import bpy
import numpy as np

argv = sys.argv[sys.argv.index("--") + 1:]
mesh_path, clip_dir, bg_path, out_dir = argv[:4]
samples = int(argv[4]) if len(argv) > 4 else 16
scene_desc = json.load(open(os.path.join(clip_dir, "scene.json")))
os.makedirs(out_dir, exist_ok=True)

raw = np.fromfile(mesh_path, dtype=np.uint8)
V, T = np.frombuffer(raw[:8].tobytes(), dtype=np.int32)
off = 8
tris = np.frombuffer(raw[off:off + 12 * T].tobytes(), dtype=np.int32).reshape(T, 3)
off += 12 * T
uvs = np.frombuffer(raw[off:off + 24 * T].tobytes(), dtype=np.float32).reshape(T * 3, 2)
off += 24 * T
parts = raw[off:off + T].astype(np.int32)
F = scene_desc["frames"]
verts = np.fromfile(os.path.join(clip_dir, "verts.bin"), dtype=np.float32).reshape(F, V, 3)

bpy.ops.wm.read_factory_settings(use_empty=True)
scn = bpy.context.scene

# ---------------------------------------------------------------- the body mesh
me = bpy.data.meshes.new("body")
me.vertices.add(V)
me.loops.add(3 * T)
me.polygons.add(T)
me.vertices.foreach_set("co", verts[0].ravel())
me.loops.foreach_set("vertex_index", tris.ravel())
me.polygons.foreach_set("loop_start", np.arange(0, 3 * T, 3, dtype=np.int32))
me.polygons.foreach_set("loop_total", np.full(T, 3, dtype=np.int32))
uvl = me.uv_layers.new(name="uv")
uvl.data.foreach_set("uv", uvs.ravel())
me.polygons.foreach_set("use_smooth", np.ones(T, dtype=bool))
body = bpy.data.objects.new("body", me)
scn.collection.objects.link(body)


def principled(name, color, rough=0.6, sss=0.0):
    m = bpy.data.materials.new(name)
    m.use_nodes = True
    b = m.node_tree.nodes["Principled BSDF"]
    b.inputs["Base Color"].default_value = (*color, 1)
    b.inputs["Roughness"].default_value = rough
    if sss > 0:
        b.inputs["Subsurface"].default_value = sss
        b.inputs["Subsurface Color"].default_value = (*color, 1)
    return m, b


def patterned(name, c1, c2, pattern):
    m, b = principled(name, c1, 0.8)
    if pattern == "plain":
        return m
    nt = m.node_tree
    tc = nt.nodes.new("ShaderNodeTexCoord")
    mix = nt.nodes.new("ShaderNodeMixRGB")
    mix.inputs["Color1"].default_value = (*c1, 1)
    mix.inputs["Color2"].default_value = (*c2, 1)
    if pattern == "stripes":
        tex = nt.nodes.new("ShaderNodeTexWave")
        tex.inputs["Scale"].default_value = 40
        tex.inputs["Distortion"].default_value = 0
        nt.links.new(tc.outputs["UV"], tex.inputs["Vector"])
        ramp = nt.nodes.new("ShaderNodeMath")
        ramp.operation = "GREATER_THAN"
        ramp.inputs[1].default_value = 0.5
        nt.links.new(tex.outputs["Fac"], ramp.inputs[0])
        nt.links.new(ramp.outputs[0], mix.inputs["Fac"])
    elif pattern == "checks":
        tex = nt.nodes.new("ShaderNodeTexChecker")
        tex.inputs["Scale"].default_value = 30
        nt.links.new(tc.outputs["UV"], tex.inputs["Vector"])
        nt.links.new(tex.outputs["Fac"], mix.inputs["Fac"])
    else:
        tex = nt.nodes.new("ShaderNodeTexNoise")
        tex.inputs["Scale"].default_value = 60
        nt.links.new(tc.outputs["UV"], tex.inputs["Vector"])
        nt.links.new(tex.outputs["Fac"], mix.inputs["Fac"])
    nt.links.new(mix.outputs["Color"], b.inputs["Base Color"])
    return m


d = scene_desc
skin = principled("skin", d["skin"], 0.5)[0]  # no subsurface: its noise at few samples speckles the skin
shirt = patterned("shirt", d["shirt"], d["shirt2"], d["pattern"])
trousers = patterned("trousers", d["trousers"], [0.8 * c for c in d["trousers"]], "noise")
shoes = principled("shoes", d["shoes"], 0.4)[0]
hair = principled("hair", d["hair"], 0.7)[0]
eyes = principled("eyes", [0.03, 0.025, 0.02], 0.2)[0]
lips = principled("lips", [0.75 * d["skin"][0], 0.5 * d["skin"][1], 0.5 * d["skin"][2]], 0.4)[0]
for m in (skin, shirt, trousers, shoes, hair, eyes, lips):
    me.materials.append(m)
# part -> material slot: 0 head/neck, 1 hands, 2 torso, 3 upper arms, 4 forearms, 5 hips/thighs,
# 6 shins, 7 feet, 8 hair, 9 eyes, 10 brows, 11 lips
slot = {0: 0, 1: 0, 2: 1, 3: 1, 4: 0 if d["short_sleeves"] else 1, 5: 2, 6: 0 if d["shorts"] else 2, 7: 3, 8: 4, 9: 5, 10: 4, 11: 6}
me.polygons.foreach_set("material_index", np.array([slot[int(p)] for p in parts], dtype=np.int32))


def quad_object(name, corners, faces):
    m = bpy.data.meshes.new(name)
    m.from_pydata([tuple(c) for c in corners], [], faces)
    o = bpy.data.objects.new(name, m)
    scn.collection.objects.link(o)
    return o


floor = quad_object("floor", d["floor"], [(0, 1, 2, 3)])
floor.is_shadow_catcher = True
if d["occluder"]:
    # corners in the order (sx, sy, sz) = (-,-,-), (-,-,+), (-,+,-), (-,+,+), (+,-,-), ...
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    occ = quad_object("occluder", d["occluder"], faces)
    om = patterned("occluder", [0.45, 0.32, 0.2], [0.3, 0.2, 0.12], "noise")
    occ.data.materials.append(om)

# ---------------------------------------------------------------- lights
world = bpy.data.worlds.new("w")
scn.world = world
world.use_nodes = True
bg = world.node_tree.nodes["Background"]
if d["light"] == "sun":
    sky = world.node_tree.nodes.new("ShaderNodeTexSky")
    sky.sky_type = "HOSEK_WILKIE"
    sdir = np.array(d["sun_dir"])
    sky.sun_direction = tuple(-sdir / np.linalg.norm(sdir))
    world.node_tree.links.new(sky.outputs["Color"], bg.inputs["Color"])
    bg.inputs["Strength"].default_value = 0.1 * d["world_strength"]  # the sky model is bright: the sun leads
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", "SUN"))
    scn.collection.objects.link(sun)
    sun.data.energy = d["sun_energy"]
    sun.data.angle = math.radians(2)
    import mathutils
    sun.rotation_euler = mathutils.Vector(sdir).to_track_quat("-Z", "Y").to_euler()
else:
    bg.inputs["Color"].default_value = (0.8, 0.78, 0.72, 1)
    bg.inputs["Strength"].default_value = 0.25 * d["world_strength"]
    import mathutils
    target = mathutils.Vector(d["light_target"])
    for nm, pos, e, size in (("key", d["key_light"], d["key_energy"], 1.5), ("fill", d["fill_light"], d["fill_energy"], 2.5)):
        lo = bpy.data.objects.new(nm, bpy.data.lights.new(nm, "AREA"))
        scn.collection.objects.link(lo)
        lo.data.energy = e
        lo.data.size = size
        lo.location = pos
        lo.rotation_euler = (target - mathutils.Vector(pos)).to_track_quat("-Z", "Y").to_euler()

# ---------------------------------------------------------------- camera, render settings
cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
scn.collection.objects.link(cam)
scn.camera = cam
W, H, f = d["width"], d["height"], d["focal_px"]
cam.data.sensor_fit = "HORIZONTAL" if W >= H else "VERTICAL"
cam.data.sensor_width = 36
cam.data.sensor_height = 36
cam.data.lens = f * 36.0 / max(W, H)
cam.data.clip_start = 0.05
cam.data.clip_end = 200
scn.render.engine = "CYCLES"
scn.cycles.device = "CPU"
scn.cycles.samples = samples
scn.cycles.use_adaptive_sampling = False
scn.cycles.use_denoising = False
scn.cycles.seed = int(d["seed"]) % 100000
scn.cycles.max_bounces = 3
scn.cycles.sample_clamp_direct = 4.0  # no fireflies at a few samples per pixel
scn.cycles.sample_clamp_indirect = 0.5
scn.cycles.diffuse_bounces = 2
scn.cycles.glossy_bounces = 1
scn.cycles.transmission_bounces = 2
scn.cycles.transparent_max_bounces = 2
scn.render.film_transparent = True
scn.render.use_persistent_data = True  # keep shaders, images and the sky between frames
scn.render.resolution_x = W
scn.render.resolution_y = H
scn.render.resolution_percentage = 100
scn.render.threads_mode = "FIXED"
scn.render.threads = int(os.environ.get("E2E_BLENDER_THREADS", "2"))
scn.view_settings.view_transform = "Standard"  # the photo passes through unchanged
scn.render.image_settings.file_format = "JPEG"
scn.render.image_settings.quality = 90
scn.render.image_settings.color_mode = "RGB"

# compositor: the render over the background photo, scaled to cover the frame
scn.use_nodes = True
nt = scn.node_tree
for n in list(nt.nodes):
    nt.nodes.remove(n)
rl = nt.nodes.new("CompositorNodeRLayers")
img = nt.nodes.new("CompositorNodeImage")
img.image = bpy.data.images.load(bg_path)
sc = nt.nodes.new("CompositorNodeScale")
sc.space = "RENDER_SIZE"
sc.frame_method = "CROP"
ao = nt.nodes.new("CompositorNodeAlphaOver")
comp = nt.nodes.new("CompositorNodeComposite")
nt.links.new(img.outputs["Image"], sc.inputs["Image"])
nt.links.new(sc.outputs["Image"], ao.inputs[1])
nt.links.new(rl.outputs["Image"], ao.inputs[2])
nt.links.new(ao.outputs["Image"], comp.inputs["Image"])

only = os.environ.get("E2E_FRAMES")  # e.g. "0,5" for a quick look
todo = [int(x) for x in only.split(",")] if only else range(F)
for fi in todo:
    me.vertices.foreach_set("co", verts[fi].ravel())
    me.update()
    scn.render.filepath = os.path.join(out_dir, "frame_%04d.jpg" % fi)
    bpy.ops.render.render(write_still=True)
print("render.py: %s: %d frames into %s" % (d["name"], len(todo), out_dir))
