"""Runs inside a real Blender with the Phong Study extension installed (verify_child_accel.py
starts it): for each scene file, Cycles' study render (one warm-up), then REPEAT rounds of a
render and the evaluator in Verify's own child process (the interpreter and environment
``bl_ext...phong_study.verify`` gives it) on the numpy path and on the compiled one. Prints one
``PHONG_BENCH`` JSON line per scene.

    blender --background --python verify_child_accel_blender.py -- REPEAT SCENE.json...
"""

import json
import subprocess
import sys
import time

import bpy
from bl_ext.user_default.phong_study import render_settings, scene_import, verify

from blender_phong.scene import Scene

#: The child: what Verify's child imports, then the kernels loaded outside the timing (a small
#: evaluation; the time it took is the path's start-up cost), then the best of REPEAT.
CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
from blender_phong import demo, evaluate
from blender_phong.scene import Scene
sc = Scene.load(sys.argv[1])
imported = time.perf_counter() - t0
t = time.perf_counter()
evaluate.evaluate(demo.build("ellipsoid", (32, 24)))   # the path's start-up: numba loads
startup = time.perf_counter() - t                       # (and compiles) on the first call
times = []
for _ in range(int(sys.argv[2])):
    t = time.perf_counter()
    ev = evaluate.evaluate(sc)
    times.append(time.perf_counter() - t)
import numpy
print(json.dumps({"path": ev.evaluator, "times": times, "imported": imported,
                  "startup": startup, "python": sys.version.split()[0],
                  "numpy": numpy.__version__, "executable": sys.executable}))
"""


def child(scene_path, repeat, path):
    env = verify.child_env()
    env["PHONG_STUDY_ACCEL"] = path
    proc = subprocess.run([verify.eval_python(), "-c", CHILD, scene_path, str(repeat)],
                          capture_output=True, text=True, env=env, timeout=1800)
    if proc.returncode != 0:
        raise SystemExit(f"the evaluator child failed ({path}): {proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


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
repeat, scenes = int(args[0]), args[1:]
for scene_path in scenes:
    study_scene(scene_path)
    row = {"scene": scene_path, "blender": bpy.app.version_string, "warmup": render(),
           "cycles": [], "numpy": [], "numba": []}
    # Rounds, each a render and one evaluation per path, so a change in the machine's load
    # falls on all three alike (this machine is shared): each round's ratios are paired.
    for _ in range(repeat):
        row["cycles"].append(render())
        for path in ("numpy", "numba"):
            row[path].append(child(scene_path, 1, path))
    print("PHONG_BENCH " + json.dumps(row), flush=True)
