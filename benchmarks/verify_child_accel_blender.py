"""Runs inside a real Blender with the Phong Study extension installed (verify_child_accel.py
starts it): for each scene file, Cycles' study render (one warm-up), then REPEAT rounds of a
render and, per path, one fresh evaluator child as the Verify button starts one per click (the
interpreter and environment ``bl_ext...phong_study.verify`` gives it). Prints one
``PHONG_BENCH`` JSON line per scene.

    blender --background --python verify_child_accel_blender.py -- REPEAT PATHS SCENE.json...

PATHS: comma-separated, each "numpy", "numba", or "numba+hugepages" (the compiled path with
numpy's huge-page advice back on, ``NUMPY_MADVISE_HUGEPAGE=1``: the child as it was before
``addon/environment.evaluator_env`` turned it off).

Nothing is warmed up inside a child: what it times first is what the user waits for. Before
the rounds, one numba child per scene evaluates it once: the first Verify after installing,
which compiles the kernels that scene needs into numba's cache (its time is printed apart).
"""

import json
import subprocess
import sys
import time

import bpy
from bl_ext.user_default.phong_study import render_settings, scene_import, verify

from blender_phong.scene import Scene

#: The child: the imports Verify's child makes and the scene; on the numba path, importing
#: numba and the kernels' module (``backend.numba_kernels``, which an evaluation's ``choose``
#: calls first; timed apart as "numba"); then its FIRST evaluation (the cached kernels load
#: inside it), then a second one in the same process, which separates the first call's costs;
#: CPU seconds and page faults of each (the machine is shared: CPU time is what load does not
#: stretch).
CHILD = r"""
import time
began = time.time()
import json, os, resource, sys
from blender_phong import backend, evaluate, raster
from blender_phong.scene import Scene
sc = Scene.load(sys.argv[1])
ready = time.time()
t = time.perf_counter()
if backend.requested() == "numba":
    backend.numba_kernels()
numba_s = time.perf_counter() - t

def usage():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime, r.ru_stime, r.ru_minflt

runs = []
for _ in range(2):
    u0, t = usage(), time.perf_counter()
    ev = evaluate.evaluate(sc)
    wall, u1 = time.perf_counter() - t, usage()
    runs.append({"wall": wall, "cpu": u1[0] - u0[0], "sys": u1[1] - u0[1],
                 "faults": u1[2] - u0[2]})
    path = ev.evaluator
    del ev
import numpy
print(json.dumps({"path": path, "first": runs[0], "second": runs[1], "began": began,
                  "ready": ready, "numba": numba_s, "python": sys.version.split()[0],
                  "numpy": numpy.__version__, "executable": sys.executable, "cpus": os.cpu_count(),
                  "threads": raster.threads()}))
"""

#: The environment each path's child gets on top of Verify's own (``verify.child_env``).
PATHS = {"numpy": {"PHONG_STUDY_ACCEL": "numpy"},
         "numba": {"PHONG_STUDY_ACCEL": "numba"},
         "numba+hugepages": {"PHONG_STUDY_ACCEL": "numba", "NUMPY_MADVISE_HUGEPAGE": "1"}}


def child(scene_path, path):
    env = verify.child_env()
    env.update(PATHS[path])
    spawned = time.time()
    proc = subprocess.run([verify.eval_python(), "-c", CHILD, scene_path], capture_output=True,
                          text=True, env=env, timeout=1800)
    if proc.returncode != 0:
        raise SystemExit(f"the evaluator child failed ({path}): {proc.stderr[-2000:]}")
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    # start-up: from starting the child to its scene loaded (interpreter, imports, scene files)
    result["startup"] = result["ready"] - spawned
    result["waited"] = result["startup"] + result["numba"] + result["first"]["wall"]
    return result


def study_scene(scene_path):
    bpy.ops.wm.read_homefile(use_empty=True)  # keeps the extension on
    scene = bpy.context.scene
    scene_import.import_scene(Scene.load(scene_path), scene, "NODES")
    render_settings.configure_study_render(scene, "CYCLES", 1)
    scene.render.filepath = scene_path.replace("scene.json", "render.exr")
    return scene


def render():
    t = time.perf_counter()
    bpy.ops.render.render(write_still=True)
    return time.perf_counter() - t


args = sys.argv[sys.argv.index("--") + 1:]
repeat, paths, scenes = int(args[0]), args[1].split(","), args[2:]
for scene_path in scenes:
    study_scene(scene_path)
    # the first Verify after installing: numba compiles what this scene needs, once
    compiled = child(scene_path, "numba")
    row = {"scene": scene_path, "blender": bpy.app.version_string, "warmup": render(),
           "compile": compiled["waited"], "cycles": [],
           **{path: [] for path in paths}}
    # Rounds, each a render and one child per path, so a change in the machine's load falls
    # on all of them alike (this machine is shared): each round's ratios are paired.
    for _ in range(repeat):
        row["cycles"].append(render())
        for path in paths:
            row[path].append(child(scene_path, path))
    print("PHONG_BENCH " + json.dumps(row), flush=True)
