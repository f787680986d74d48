"""What the live-light handler costs on each depsgraph update (docs/gui.md, "Lights are the
scene's lights, live"): a study applied to one sphere in a scene of N other objects, two
lights. Timed (medians of 30): the handler's check after an ordinary update (a light moved:
its kept light objects, no walk), the full check it makes when objects were added or deleted
(a walk over the scene's objects and the materials), and one depsgraph update of a light
moved, handler included.

    .venv311/bin/python benchmarks/bench_live_lights.py [N ...]
"""

import statistics
import sys
import time

import bpy
import phong_study
from phong_study import headless, livesync, study


def median_seconds(fn, repeat=30):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def measure(scene, point):
    """(ordinary check, full check, update) in seconds for ``scene``, ``point`` its light."""
    livesync._check(scene, True)
    check = median_seconds(lambda: livesync._check(scene, False))
    # the full check: the walk over the objects, then every study material's light set
    full = median_seconds(lambda: (livesync._check(scene, True),
                                   livesync.stale_materials(scene)))

    def moved():
        point.location.x += 1e-3
        bpy.context.view_layer.update()
    return check, full, median_seconds(moved)


def main(sizes):
    phong_study.register()
    for n in sizes:
        scene = headless.build_demo_sphere()   # a factory reset, the sphere, Point and Sun
        for i in range(n):
            ob = bpy.data.objects.new(f"Empty{i}", None)
            scene.collection.objects.link(ob)
        study.apply_study([bpy.data.objects["Sphere"]], scene)
        bpy.context.view_layer.update()
        check, full, update = measure(scene, bpy.data.objects["Point"])
        print(f"N={n:6d} objects: ordinary check {check * 1e3:.3f} ms, full check "
              f"{full * 1e3:.3f} ms, depsgraph update (light moved, handler included) "
              f"{update * 1e3:.3f} ms; ordinary check / update {check / update:.4f}", flush=True)
    headless.finish(0)


if __name__ == "__main__":
    main([int(a) for a in sys.argv[1:]] or [10, 1000, 10000])
