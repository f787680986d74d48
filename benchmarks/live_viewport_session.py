"""Inside a real Blender GUI: how fast Material Preview follows a moving light (run by
benchmarks/live_viewport.py)::

    DISPLAY=:99 blender --factory-startup --python live_viewport_session.py -- OUT.json TRIS...

For each triangle count, a smooth UV sphere, one point light, the viewport in Material Preview
through the camera; first with a plain Principled material (EEVEE's own cost), then with the
study applied, in each mode (flat, Gouraud, Phong):
- latency: the light moves (from a timer, as a drag moves it), then the time until the viewport
  has drawn its next frame (a POST_PIXEL draw handler stamps each frame); median of 15 moves,
  each after the previous frame has settled;
- sustained rate: the light moves on every event-loop turn for 3 s; frames drawn per second;
- the depsgraph's share: the time from the move to the end of the depsgraph update (the
  geometry nodes re-evaluate in flat and Gouraud mode).
"""

import json
import math
import os
import statistics
import sys
import time

import bpy

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests",
                                "real_blender"))
from gui_driver import Driver  # noqa: E402

ARGS = sys.argv[sys.argv.index("--") + 1:]
OUT, COUNTS = ARGS[0], [int(a) for a in ARGS[1:]]
D = Driver(os.path.dirname(OUT))
R = D.result
draws, updates = [], []


def on_draw():
    draws.append(time.perf_counter())


def on_update(scene, depsgraph):
    updates.append(time.perf_counter())


def build(triangles):
    """A fresh scene: sphere of about ``triangles`` triangles with a plain Principled material,
    a point light, a camera. Returns (sphere, light, triangles)."""
    import bmesh
    for ob in list(bpy.data.objects):
        bpy.data.objects.remove(ob)
    scene = bpy.context.scene
    rings = max(3, round(math.sqrt(triangles / 4.0)))
    mesh = bpy.data.meshes.new("Sphere")
    bm = bmesh.new()
    bmesh.ops.create_uvsphere(bm, u_segments=2 * rings, v_segments=rings, radius=1.0)
    bmesh.ops.triangulate(bm, faces=bm.faces)
    bm.to_mesh(mesh)
    bm.free()
    mesh.polygons.foreach_set("use_smooth", [True] * len(mesh.polygons))
    sphere = bpy.data.objects.new("Sphere", mesh)
    scene.collection.objects.link(sphere)
    light = bpy.data.objects.new("Key", bpy.data.lights.new("Key", "POINT"))
    light.location = (2.5, -3.0, 3.0)
    scene.collection.objects.link(light)
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    cam.location = (0.0, -5.0, 0.0)
    cam.rotation_euler = (math.pi / 2, 0.0, 0.0)
    scene.collection.objects.link(cam)
    scene.camera = cam
    for ob in scene.objects:
        ob.select_set(ob is sphere)
    bpy.context.view_layer.objects.active = sphere
    material = bpy.data.materials.new("Clay")
    if material.node_tree is None:
        material.use_nodes = True
    mesh.materials.append(material)
    return sphere, light, len(mesh.polygons)


def apply_study():
    v3d = D.area("VIEW_3D")
    with bpy.context.temp_override(window=D.window, area=v3d,
                                   region=D.region(v3d, "WINDOW")):
        bpy.ops.phong.apply_study()


def settle():
    for _ in range(900):
        if not bpy.app.is_job_running("SHADER_COMPILATION"):
            break
        yield 0.2
    yield 2.0


def steps():
    v3d = D.area("VIEW_3D")
    space = v3d.spaces.active
    space.shading.type = "MATERIAL"
    space.region_3d.view_perspective = "CAMERA"
    view = D.region(v3d, "WINDOW")
    R["viewport"] = [view.width, view.height]
    R["blender"] = bpy.app.version_string
    R["renderer"] = _renderer()
    handle = bpy.types.SpaceView3D.draw_handler_add(on_draw, (), "WINDOW", "POST_PIXEL")
    bpy.app.handlers.depsgraph_update_post.append(on_update)
    R["runs"] = []
    for count in COUNTS:
        sphere, light, triangles = build(count)
        # First Blender's own Principled material (no study): what EEVEE costs by itself.
        for mode in ("PRINCIPLED", "FLAT", "GOURAUD", "PHONG"):
            if mode == "FLAT":
                apply_study()
            if mode != "PRINCIPLED":
                sphere.active_material.phong_study.shading_mode = mode
            yield from settle()
            latencies, graph = [], []
            for k in range(15):
                start = time.perf_counter()
                light.location.x = 2.5 + (0.3 if k % 2 == 0 else -0.3)
                while not draws or draws[-1] <= start:
                    if time.perf_counter() - start > 30:
                        break
                    yield 0.0
                frame = next(t for t in draws if t > start)
                latencies.append(frame - start)
                done = [t for t in updates if start < t <= frame]
                graph.append((done[-1] - start) if done else 0.0)
                yield 0.3
            first, moves = len(draws), 0
            start = time.perf_counter()
            while time.perf_counter() - start < 3.0:
                light.location.x = 2.5 + 0.3 * math.sin(moves * 0.3)
                moves += 1
                yield 0.0
            elapsed = time.perf_counter() - start
            R["runs"].append({
                "triangles": triangles, "mode": mode.lower(),
                "latency_ms": 1000 * statistics.median(latencies),
                "latency_ms_all": [round(1000 * t, 1) for t in latencies],
                "depsgraph_ms": 1000 * statistics.median(graph),
                "sustained_fps": (len(draws) - first) / elapsed, "moves": moves})
            print(json.dumps(R["runs"][-1]), flush=True)
    bpy.types.SpaceView3D.draw_handler_remove(handle, "WINDOW")
    with open(OUT, "w", encoding="utf-8") as f:
        json.dump(R, f, indent=1)


def _renderer():
    try:
        import gpu
        return f"{gpu.platform.vendor_get()} {gpu.platform.renderer_get()}"
    except Exception:  # noqa: BLE001 - only for the record
        return "unknown"


D.run(steps(), first_wait=3.0)
