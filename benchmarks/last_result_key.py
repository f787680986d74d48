"""What Last Result's out-of-date check costs per redraw of the Phong tab: ``stale_reason`` on a
UV sphere of 512 x 256 segments (130 562 vertices) with the study applied, in a bpy process.

    .venv311/bin/python benchmarks/last_result_key.py

Figure of record in docs/gui.md ("Last Result belongs to one run").
"""

import time

import bpy
import phong_study

REPEAT = 20

bpy.ops.wm.read_factory_settings(use_empty=True)
phong_study.register()
bpy.ops.mesh.primitive_uv_sphere_add(segments=512, ring_count=256)
sphere = bpy.context.object
camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
bpy.context.scene.collection.objects.link(camera)
bpy.context.scene.camera = camera
bpy.ops.phong.apply_study()

from phong_study import headless, last_result  # noqa: E402

scene = bpy.context.scene
last_result.record(scene, last_result.RENDER, last_result.study_key(scene))
t0 = time.perf_counter()
for _ in range(REPEAT):
    last_result.stale_reason(scene)
ms = 1000 * (time.perf_counter() - t0) / REPEAT
print(f"{len(sphere.data.vertices)} vertices: stale_reason {ms:.1f} ms per redraw "
      f"(Blender {bpy.app.version_string})", flush=True)
headless.finish(0)
