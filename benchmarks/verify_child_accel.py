"""The evaluator where the Verify button runs it, numpy against the compiled kernels, beside
Cycles' study render of the same scene, in one run of a real Blender.

    .venv311/bin/python benchmarks/verify_child_accel.py [--repeat 5] [--triangles 100000]
        [--hugepages]

Builds the platform zip with the kernels for that Blender's Python (``tools/build_extension.py
--platform linux-x64 --python X.Y``), installs it with Blender's own installer into a fresh user
folder of the real Blender (the CI's Debian 5.2.2 chroot, or ``$PHONG_REAL_BLENDER``), and runs
``verify_child_accel_blender.py`` inside it: per mode (flat, Gouraud, Phong) the 1920x1080
sphere with 4 lights of ``bench_evaluator.sphere_scene``: the first Verify after installing
(numba compiles the kernels the scene needs; printed apart), Cycles' study render (one
warm-up), then REPEAT rounds of one render and, per path, one FRESH child as the button starts
one per click (the interpreter and environment ``phong_study.verify`` gives it;
``$PHONG_STUDY_ACCEL=numpy``, ``=numba``), timing its first evaluation with nothing warmed up,
then a second one in the same child. ``--hugepages`` adds the path "numba+hugepages": the
compiled path with numpy's huge-page advice on, as the child was before
``addon/environment.evaluator_env`` turned it off.

Printed per mode and path: the first evaluation (what the user waits for besides start-up),
best of the rounds and its ratio to the best render, the median of the rounds' own ratios (a
round's timings are close in time, so a change in load falls on them alike), the second
evaluation in the same child (best), the first's CPU and kernel (sys) seconds (medians), and
start-up (starting the child to its scene loaded: interpreter, imports, scene files) and, on
the compiled path, importing numba and the kernels' module, and the best of "child to
evaluated" (start-up + numba + first evaluation: the click's wait for the evaluation). All
within this one run.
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


def median(values):
    values = sorted(values)
    return values[len(values) // 2]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--triangles", type=int, default=100000)
    ap.add_argument("--size", default="1920x1080")
    ap.add_argument("--hugepages", action="store_true",
                    help="also the compiled path with numpy's huge-page advice on (the child "
                         "before the fix)")
    args = ap.parse_args(argv)
    paths = ["numpy", "numba"] + ["numba+hugepages"] * args.hugepages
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
                       str(args.repeat), ",".join(paths), *scenes], env=env, timeout=3600)
        rows = [json.loads(line.split(" ", 1)[1]) for line in proc.stdout.splitlines()
                if line.startswith("PHONG_BENCH ")]
        if proc.returncode != 0 or len(rows) != len(MODES):
            raise SystemExit(f"the Blender run failed:\n{proc.stdout[-2000:]}\n"
                             f"{proc.stderr[-3000:]}")
    first = rows[0]["numba"][0]
    print(f"Blender {rows[0]['blender']}; Verify's child: {first['executable']} (Python "
          f"{first['python']}, numpy {first['numpy']}, {first['cpus']} CPUs, "
          f"{first['threads']} evaluator threads); load {load()}")
    worst = {path: [0.0, 0.0] for path in paths}
    for mode, row in zip(MODES, rows):
        cy = min(row["cycles"])
        print(f"{w}x{h} {args.triangles // 1000}k tris 4 lights {mode:8s} Cycles {cy:.3f} s "
              f"(its first Verify after installing, numba compiling what its cache lacks: "
              f"{row['compile']:.1f} s)")
        for path in paths:
            runs = row[path]
            t = min(r["first"]["wall"] for r in runs)
            paired = median([r["first"]["wall"] / c for r, c in zip(runs, row["cycles"])])
            worst[path] = [max(worst[path][0], t / cy), max(worst[path][1], paired)]
            start = sorted(r["startup"] for r in runs)
            numba = sorted(r["numba"] for r in runs)
            waited = min(r["waited"] for r in runs)
            label = runs[0]["path"].split(" (")[0] + ("+hugepages" if "huge" in path else "")
            print(f"    {label:24s} first {t:.3f} s = {t / cy:.2f} x "
                  f"(median of rounds {paired:.2f} x; "
                  f"cpu {median([r['first']['cpu'] for r in runs]):.2f} s, "
                  f"sys {median([r['first']['sys'] for r in runs]):.2f} s) | "
                  f"second {min(r['second']['wall'] for r in runs):.3f} s "
                  f"(cpu {median([r['second']['cpu'] for r in runs]):.2f} s) | "
                  f"start-up {start[0]:.2f}-{start[-1]:.2f} s"
                  + (f" + numba {numba[0]:.2f}-{numba[-1]:.2f} s" if path != "numpy" else "")
                  + f" | child to evaluated {waited:.2f} s = {waited / cy:.2f} x", flush=True)
    for path in paths:
        best, med = (f"{'meets' if x <= 0.5 else 'misses'} (worst {x:.2f})" for x in worst[path])
        print(f"goal (first evaluation in a fresh Verify child <= 0.5 x Cycles, every mode), "
              f"{path}: best of rounds {best}; median of rounds {med}")
    print(uptime())
    return 0


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    sys.exit(main())
