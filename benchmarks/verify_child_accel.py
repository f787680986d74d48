"""The evaluator where the Verify button runs it, numpy against the compiled kernels, beside
Cycles' study render of the same scene, in one run of a real Blender.

    .venv311/bin/python benchmarks/verify_child_accel.py [--repeat 3] [--triangles 100000]

Builds the platform zip with the kernels for that Blender's Python (``tools/build_extension.py
--platform linux-x64 --python X.Y``), installs it with Blender's own installer into a fresh user
folder of the real Blender (the CI's Debian 5.2.2 chroot, or ``$PHONG_REAL_BLENDER``), and runs
``verify_child_accel_blender.py`` inside it: per mode (flat, Gouraud, Phong) the 1920x1080
sphere with 4 lights of ``bench_evaluator.sphere_scene``: Cycles' study render (one warm-up),
then REPEAT rounds of one render and one evaluation in Verify's child (the interpreter and
environment ``phong_study.verify`` gives it) with ``$PHONG_STUDY_ACCEL=numpy`` and ``=numba``
(each after a small evaluation that loads the path: its start-up, shown apart). Printed: the
best of each side and its ratio, and the median of the rounds' own ratios (a round's three
timings are close in time, so a change in load falls on them alike). All within this one run.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE.parent), str(HERE)]

from bench_evaluator import load, machine, sphere_scene  # noqa: E402

from tools.real_blender import RealBlender  # noqa: E402

MODES = ("flat", "gouraud", "phong")


def uptime() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--triangles", type=int, default=100000)
    ap.add_argument("--size", default="1920x1080")
    args = ap.parse_args(argv)
    w, h = (int(x) for x in args.size.split("x"))
    print(uptime(), flush=True)
    print(f"host: {machine()}", flush=True)
    with RealBlender() as rb:
        rb.copy_project()
        python = rb.python_version()
        zip_path, env, install = rb.install_extension(
            ("--platform", "linux-x64", "--python", python))
        if install.returncode != 0:
            raise SystemExit(f"installing {zip_path.name} failed: {install.stderr[-2000:]}")
        print(f"installed {zip_path.name} ({zip_path.stat().st_size / 1e6:.1f} MB) into "
              f"{rb.kind} Blender (Python {python})", flush=True)
        scenes = []
        for mode in MODES:
            folder = rb.work / "bench" / mode
            folder.mkdir(parents=True)
            sphere_scene(args.triangles, w, h, 4, mode).save(folder / "scene.json")
            scenes.append(rb.path(folder / "scene.json"))
        script = rb.path(rb.work / "project" / "benchmarks" / "verify_child_accel_blender.py")
        proc = rb.run([rb.blender, "--background", "--python", script, "--",
                       str(args.repeat), *scenes], env=env, timeout=3600)
        rows = [json.loads(line.split(" ", 1)[1]) for line in proc.stdout.splitlines()
                if line.startswith("PHONG_BENCH ")]
        if proc.returncode != 0 or len(rows) != len(MODES):
            raise SystemExit(f"the Blender run failed:\n{proc.stdout[-2000:]}\n"
                             f"{proc.stderr[-3000:]}")
    first = rows[0]["numba"][0]
    print(f"Blender {rows[0]['blender']}; Verify's child: {first['executable']} (Python "
          f"{first['python']}, numpy {first['numpy']}); load {load()}")
    worst = {"numpy": 0.0, "numba": 0.0}
    for mode, row in zip(MODES, rows):
        cy = min(row["cycles"])
        parts = [f"{w}x{h} {args.triangles // 1000}k tris 4 lights {mode:8s} "
                 f"Cycles {cy:.3f} s"]
        for path in ("numpy", "numba"):
            runs = row[path]
            t = min(r["times"][0] for r in runs)
            paired = sorted(r["times"][0] / c for r, c in zip(runs, row["cycles"]))
            median = paired[len(paired) // 2]
            worst[path] = max(worst[path], t / cy)
            start = sorted(r["imported"] + r["startup"] for r in runs)
            parts.append(f"{runs[0]['path'].split(' (')[0]:12s} {t:.3f} s = {t / cy:.2f} x "
                         f"(paired median {median:.2f}; start-up {start[0]:.2f}-"
                         f"{start[-1]:.2f} s)")
        print(" | ".join(parts), flush=True)
    for path in ("numpy", "numba"):
        verdict = "meets" if worst[path] <= 0.5 else "misses"
        print(f"goal (evaluator <= 0.5 x Cycles in Verify's child, every mode, best of each), "
              f"{path}: {verdict} (worst {worst[path]:.2f})")
    print(uptime())
    return 0


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    sys.exit(main())
