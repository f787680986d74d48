"""Runs inside a bpy process: projects points with Blender's own world_to_camera_view for a list
of camera set-ups and prints the results as JSON on the last stdout line."""

import json
import sys

import bpy
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Matrix, Vector

cases = json.loads(sys.argv[-1])
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
cam_data = bpy.data.cameras.new("Cam")
cam = bpy.data.objects.new("Cam", cam_data)
scene.collection.objects.link(cam)
scene.camera = cam
out = []
for case in cases:
    for key in ("type", "lens", "sensor_width", "sensor_height", "sensor_fit", "shift_x",
                "shift_y", "ortho_scale", "clip_start", "clip_end"):
        setattr(cam_data, key, case[key])
    r = scene.render
    r.resolution_x, r.resolution_y = case["resolution_x"], case["resolution_y"]
    r.resolution_percentage = case["resolution_percentage"]
    r.pixel_aspect_x, r.pixel_aspect_y = case["pixel_aspect_x"], case["pixel_aspect_y"]
    cam.matrix_world = Matrix(case["matrix_world"])
    bpy.context.view_layer.update()
    out.append([list(world_to_camera_view(scene, cam, Vector(p))) for p in case["points"]])
print(json.dumps(out))
