# tools/blender/render_glb.py — renders an mtc motion.glb lit (its PBR material and normals) with
# Cycles on the CPU, for docs/glb_render.png:
#   blender -b --factory-startup --python tools/blender/render_glb.py -- motion.glb OUT.png [FRAME] [head]
# (head: a close-up of the head and shoulders instead of the whole body)
# The GLB is in mtc's world frame (Y up, the person at the origin facing +Z), which Blender's
# glTF importer turns into Z up facing -Y; the camera stands 4.6 m in front at hip height.
# Debian's Blender 3.4 has no OpenImageDenoise: denoising is off.
import math
import sys

import bpy
import numpy

if not hasattr(numpy, "bool"):
    numpy.bool = bool

args = sys.argv[sys.argv.index("--") + 1:]
glb, out = args[0], args[1]
frame = int(args[2]) if len(args) > 2 else 1
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
bpy.ops.import_scene.gltf(filepath=glb)
scene.frame_set(frame)
# floor
bpy.ops.mesh.primitive_plane_add(size=6, location=(0, 0, 0))
floor = bpy.context.object
mat = bpy.data.materials.new("floor")
mat.use_nodes = True
mat.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (0.35, 0.37, 0.4, 1)
floor.data.materials.append(mat)
cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
scene.collection.objects.link(cam)
cam.location = (0.8, -4.6, 0.95)
cam.rotation_euler = (math.radians(89), 0, math.radians(10))
if len(args) > 3 and args[3] == "head":
    cam.location = (0.25, -1.3, 1.45)
    cam.rotation_euler = (math.radians(90), 0, math.radians(10))
scene.camera = cam
sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", "SUN"))
sun.data.energy = 3.0
sun.rotation_euler = (math.radians(50), math.radians(10), math.radians(30))
scene.collection.objects.link(sun)
world = bpy.data.worlds.new("w")
world.use_nodes = True
world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.55, 0.6, 0.7, 1)
world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.6
scene.world = world
scene.render.engine = "CYCLES"
scene.cycles.device = "CPU"
scene.cycles.samples = 32
scene.cycles.use_denoising = False
scene.render.resolution_x, scene.render.resolution_y = 640, 480
scene.render.filepath = out
bpy.ops.render.render(write_still=True)
print("MTC rendered", out)
