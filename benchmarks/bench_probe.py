"""Latency of one probe reading (docs/performance.md#the-probe): what a pointer move costs, at 20k
and 100k triangles (figures in docs/performance.md).

    .venv311/bin/python benchmarks/bench_probe.py [--triangles 20000 100000] [--hovers 200]

Runs in bpy (the wheel): a smooth UV sphere with the study applied, one point light and one
sun, a 1920×1080 camera. *hover* is ``phong_study.probe.probe_ray`` for a ray through a random
render pixel on the sphere: Blender's ray cast of the evaluated scene, the polygon → loop
triangle lookup, ``blender_phong.probe.at_point`` (the three modes, five shading points, each
light) and ``at_pixel`` (the same at the pixel's centre). Its parts are timed apart: *ray cast*
(``scene.ray_cast`` alone), *formula* (``at_point`` alone), *full search* (``locate`` over all
the object's triangles, the fallback when Blender's face index names none that holds the
point). *export* is the once-per-depsgraph-update cost (``export.scene_for_evaluator``, the
polygon table, ``blender_phong.probe.prepare``), never paid per move. Medians and 95th
percentiles over ``--hovers`` moves.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import time


def _cpu():
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def build(triangles):
    import bpy
    bpy.ops.wm.read_factory_settings(use_empty=True)
    import phong_study
    if not hasattr(bpy.types.Scene, "phong_study"):   # a second size: still registered
        phong_study.register()
    rings = max(3, round(math.sqrt(triangles / 4.0)))
    bpy.ops.mesh.primitive_uv_sphere_add(segments=2 * rings, ring_count=rings, radius=1.0)
    sphere = bpy.context.active_object
    bpy.ops.object.shade_smooth()
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = 1920, 1080
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    cam.location = (0.0, -4.6, 0.0)
    cam.rotation_euler = (math.pi / 2, 0.0, 0.0)
    scene.camera = cam
    for name, kind, loc in (("Key", "POINT", (2.0, -4.0, 3.0)), ("Fill", "SUN", (0, 0, 5))):
        ob = bpy.data.objects.new(name, bpy.data.lights.new(name, kind))
        scene.collection.objects.link(ob)
        ob.location = loc
    sphere.select_set(True)
    bpy.context.view_layer.objects.active = sphere
    bpy.ops.phong.apply_study()
    return scene, sphere


def stats(seconds):
    import numpy as np
    ms = np.asarray(seconds) * 1000.0
    return {"median_ms": float(np.median(ms)), "p95_ms": float(np.percentile(ms, 95))}


def run(triangles, hovers):
    import bpy
    import numpy as np
    from phong_study import probe

    from blender_phong import probe as core

    build(triangles)
    exports = probe.STATE.exports
    t0 = time.perf_counter()
    probe.STATE.dirty = True
    prepared = probe.prepared_scene(bpy.context)
    export_s = time.perf_counter() - t0
    cam = prepared.scene.camera
    w, h = 1920, 1080
    rng = np.random.default_rng(1)
    origin = cam.position
    # rays through random pixels whose centre ray meets the sphere (the camera sees it whole)
    rays = []
    while len(rays) < hovers:
        x, y = int(rng.integers(0, w)), int(rng.integers(0, h))
        u = (x + 0.5) / w * 2 - 1
        v = 1 - (y + 0.5) / h * 2
        if u * u * (w / h) ** 2 + v * v < 0.15:
            rays.append((x, y))
    depsgraph = bpy.context.evaluated_depsgraph_get()
    times = {"hover": [], "ray cast": [], "formula": [], "full search": []}
    n_tri = len(prepared.scene.objects[0].triangles)
    for x, y in rays:
        # the direction through the pixel centre, from the evaluator's own camera model
        d = _pixel_direction(cam, x, y)
        t = time.perf_counter()
        r = probe.probe_ray(bpy.context, origin, d)
        times["hover"].append(time.perf_counter() - t)
        t = time.perf_counter()
        bpy.context.scene.ray_cast(depsgraph, tuple(origin), tuple(d))
        times["ray cast"].append(time.perf_counter() - t)
        hit = r["hit"]
        t = time.perf_counter()
        core.at_point(prepared, hit["object"], hit["triangle"], bary=hit["barycentric"])
        times["formula"].append(time.perf_counter() - t)
        t = time.perf_counter()
        core.locate(prepared, hit["object"], np.array(hit["point"]))
        times["full search"].append(time.perf_counter() - t)
    assert probe.STATE.exports == exports + 1   # one export for all the hovers
    return {"triangles": n_tri, "hovers": hovers, "export_ms": export_s * 1000.0,
            **{k: stats(v) for k, v in times.items()}}


def _pixel_direction(cam, x, y):
    """World direction of the ray through render pixel (x, y)'s centre (perspective)."""
    import numpy as np

    from blender_phong import transform
    xmin, xmax, ymin, ymax = transform.viewplane(cam)
    w, h = transform.image_size(cam)
    px = xmin + (x + 0.5) / w * (xmax - xmin)
    py = ymax - (y + 0.5) / h * (ymax - ymin)
    local = np.array([px, py, -cam.clip_start])
    rot = cam.matrix_world[:3, :3] / np.linalg.norm(cam.matrix_world[:3, :3], axis=0)
    return rot @ local


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--triangles", type=int, nargs="+", default=[20000, 100000])
    p.add_argument("--hovers", type=int, default=200)
    args = p.parse_args(argv)
    import bpy
    load = os.getloadavg()
    rows = [run(n, args.hovers) for n in args.triangles]
    print(f"bpy {bpy.app.version_string}, {_cpu()}, nproc {os.cpu_count()}, load "
          f"{load[0]:.2f} before, {os.getloadavg()[0]:.2f} after")
    print(" triangles   export   hover (median / p95)   ray cast   formula   full search")
    for r in rows:
        print(f"{r['triangles']:>10} {r['export_ms']:7.0f} ms  {r['hover']['median_ms']:6.2f} / "
              f"{r['hover']['p95_ms']:6.2f} ms     {r['ray cast']['median_ms']:6.3f} ms "
              f"{r['formula']['median_ms']:6.2f} ms  {r['full search']['median_ms']:6.2f} ms")
    print("JSON " + json.dumps(rows))
    from phong_study.headless import finish
    finish(0)


if __name__ == "__main__":
    main()
