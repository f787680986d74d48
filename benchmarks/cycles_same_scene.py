"""Runs in a bpy process: render a blender_phong scene file with the study settings in Cycles
and print the render times (one warm-up, then ``repeat`` timed renders) as JSON.

    cycles_same_scene.py SCENE.json OUT_DIR REPEAT
"""

import json
import os
import sys
import time

import bpy
import phong_study
from phong_study import headless, render_settings, scene_import

from blender_phong.scene import Scene

scene_path, out_dir, repeat = sys.argv[1], sys.argv[2], int(sys.argv[3])
bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
phong_study.register()
scene = bpy.context.scene
t0 = time.perf_counter()
scene_import.import_scene(Scene.load(scene_path), scene, "NODES")
render_settings.configure_study_render(scene, "CYCLES", 1)
scene.render.filepath = os.path.join(out_dir, "render.exr")
build = time.perf_counter() - t0
times = []
for _ in range(repeat + 1):                      # the first is the warm-up (kernel, sync)
    t = time.perf_counter()
    bpy.ops.render.render(write_still=True)
    times.append(time.perf_counter() - t)
print(json.dumps({"build": build, "warmup": times[0], "renders": times[1:],
                  "blender": bpy.app.version_string}))
headless.finish(0)
