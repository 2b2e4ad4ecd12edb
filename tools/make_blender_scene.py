#!/usr/bin/env python3
"""Writes tests/data/blender_sun.glb with Blender's own glTF exporter.

The scene is what a cloud artist makes in Blender: a mesh named "Cloud" (an
icosphere of radius 1, centred 1 m above the ground), a camera aimed at it with
the default 50 mm lens and 36 mm sensor at a 640x480 render size, and a sun of
strength 3 W/m2 (Blender's units) coming from above and to the side. Blender's
exporter writes the sun as a KHR_lights_punctual directional light in lux
(683 lm/W x 3 W/m2 = 2049), the camera with its yfov and aspect ratio, and
converts Blender's Z-up to glTF's Y-up. tests/test_gltf.c (blender_scene)
renders the file and checks its exposure and framing.

Needs the bpy module (Blender as a Python module) from PyPI, which matches one
Python version (bpy 4.2: Python 3.11):
    python3.11 -m venv /tmp/bpy && /tmp/bpy/bin/pip install bpy==4.2.0
    /tmp/bpy/bin/python tools/make_blender_scene.py [OUT.glb]
"""
import math
import os
import sys

import bpy
from mathutils import Vector

out = sys.argv[1] if len(sys.argv) > 1 else os.path.join(
    os.path.dirname(os.path.abspath(__file__)), "..", "tests", "data", "blender_sun.glb")

bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
scene.render.resolution_x, scene.render.resolution_y = 640, 480

bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=3, radius=1.0, location=(0.0, 0.0, 1.0))
bpy.context.active_object.name = "Cloud"
bpy.context.active_object.data.name = "Cloud"

cam_data = bpy.data.cameras.new("Camera")
cam_data.lens, cam_data.sensor_width = 50.0, 36.0
cam = bpy.data.objects.new("Camera", cam_data)
scene.collection.objects.link(cam)
cam.location = (6.0, -6.0, 3.0)
# aim the camera's -Z at the cloud's centre, its Y up
cam.rotation_euler = (Vector((0.0, 0.0, 1.0)) - cam.location).to_track_quat("-Z", "Y").to_euler()
scene.camera = cam

sun_data = bpy.data.lights.new("Sun", type="SUN")
sun_data.energy = 3.0  # W/m2, the strength Blender's light panel shows
sun = bpy.data.objects.new("Sun", sun_data)
scene.collection.objects.link(sun)
sun.rotation_euler = (math.radians(40.0), 0.0, math.radians(30.0))

bpy.ops.export_scene.gltf(filepath=os.path.abspath(out), export_format="GLB",
                          export_cameras=True, export_lights=True, export_yup=True,
                          export_apply=True, export_materials="NONE")
print("wrote", os.path.abspath(out), os.path.getsize(out), "bytes")
