"""What users feel: the whole Verify round trip (render, export, evaluate, compare, report) on the
demo scene, from the CLI and from the Verify button.

    python benchmarks/verify_roundtrip.py [--sizes 320x240,1920x1080] [--repeat 2]

CLI: ``blender-phong render --demo sphere --resolution W H -o DIR`` then ``blender-phong verify
DIR``, each timed as a whole process (Blender start-up included), best of ``--repeat``.
Button: in one bpy process (tests' bpy wheel, as Blender runs the add-on), the demo scene is
built, the study applied, and ``bpy.ops.phong.verify()`` (the Verify button: render, export, then
``python -m blender_phong.cli verify DIR --json`` in a child process, as addon/verify.py does)
is timed, one warm-up then best of ``--repeat``. Prints one line per case.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

BUTTON = r"""
import json, sys, time
import bpy
import phong_study
from phong_study import headless, preflight, study

out, w, h, repeat = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
scene = headless.build_demo_sphere()
phong_study.register()
scene.render.resolution_x, scene.render.resolution_y = w, h
objects = preflight.rendered_meshes(scene)
study.apply_study(objects, scene, {"shading_mode": "PHONG", "backend": "NODES"})
scene.phong_study.output_dir = out
scene.phong_study.engine = "CYCLES"  # the study renders with Blender's engine: Cycles, as before
times = []
for _ in range(repeat + 1):
    t = time.perf_counter()
    result = bpy.ops.phong.verify()
    times.append(time.perf_counter() - t)
s = scene.phong_study
print(json.dumps({"times": times, "result": list(result), "summary": s.summary,
                  "render_time": s.render_time}))
headless.finish(0)
"""


def cli_roundtrip(w, h, repeat):
    best_render = best_verify = float("inf")
    summary = None
    for _ in range(repeat):
        with tempfile.TemporaryDirectory() as tmp:
            out = os.path.join(tmp, "out")
            t = time.perf_counter()
            subprocess.run([sys.executable, "-m", "phong_cli", "render", "--demo",
                            "sphere", "--resolution", str(w), str(h), "-o", out],
                           check=True, capture_output=True, text=True, timeout=1800)
            best_render = min(best_render, time.perf_counter() - t)
            t = time.perf_counter()
            proc = subprocess.run([sys.executable, "-m", "blender_phong.cli", "verify", out],
                                  capture_output=True, text=True, timeout=1800)
            best_verify = min(best_verify, time.perf_counter() - t)
            summary = proc.stdout.splitlines()[0] if proc.stdout else proc.stderr
    return best_render, best_verify, summary


def button_roundtrip(w, h, repeat):
    from phong_cli import blender_runner

    with tempfile.TemporaryDirectory() as tmp:
        script = os.path.join(tmp, "button.py")
        with open(script, "w", encoding="utf-8") as f:
            f.write(BUTTON)
        proc = blender_runner.run_script(script, [tmp, str(w), str(h), str(repeat)],
                                         capture=True, timeout=1800)
        if proc.returncode != 0:
            raise SystemExit(f"the Verify button run failed:\n{proc.stderr[-3000:]}")
        return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="320x240,1920x1080")
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args(argv)
    for size in args.sizes.split(","):
        w, h = (int(x) for x in size.split("x"))
        render, verify, summary = cli_roundtrip(w, h, args.repeat)
        print(f"{w}x{h} CLI: render {render:.2f} s + verify {verify:.2f} s = "
              f"{render + verify:.2f} s; {summary}", flush=True)
        b = button_roundtrip(w, h, args.repeat)
        warm = min(b["times"][1:])
        print(f"{w}x{h} Verify button: {warm:.2f} s (first {b['times'][0]:.2f} s, of which "
              f"the study render {b['render_time']:.2f} s); {b['summary']}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
