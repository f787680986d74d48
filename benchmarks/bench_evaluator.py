"""Benchmark of the evaluator (blender_phong.evaluate) on a UV sphere.

Each case runs in its own child process so its peak memory (ru_maxrss of that child) is the
case's own. Prints one line per case and a summary; figures are recorded in docs/performance.md.

    python benchmarks/bench_evaluator.py --cycles   # the full table (about 10 minutes on 2 cores)
    python benchmarks/bench_evaluator.py --quick    # the headline case only
    python benchmarks/bench_evaluator.py --cycles --modes   # 100k, every mode (about 2 minutes)

Cases: 1920×1080 with ~20k and ~100k triangles, 4 lights, each shading mode, on both paths of
the evaluator (numba's kernels when installed, and numpy alone; with ``--cycles`` also Cycles'
study render of the same scene, per mode, in the same run: the ratio); then growth
with pixels (320×240 … 3840×2160, 100k triangles) and with triangles (1k … 1M at 1920×1080, and
1M at 3840×2160), per-pixel Phong with 4 lights, each with its peak memory.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import subprocess
import sys
import time

import numpy as np


def sphere_scene(triangles, width, height, lights, mode):
    """A smooth UV sphere of about ``triangles`` triangles filling ~90 % of the frame height."""
    from blender_phong import demo, meshgen
    from blender_phong.scene import Light, Material, MeshObject, Scene

    rings = max(3, round(math.sqrt(triangles / 4.0)))      # 2·seg·(rings−1), seg = 2·rings
    mesh = meshgen.uv_sphere(2 * rings, rings)
    ob = MeshObject(name="Sphere", matrix_world=np.eye(4), positions=mesh.positions,
                    triangles=mesh.triangles, corner_normals=mesh.corner_normals)
    mat = Material(name="m", shading=mode, exponent=32.0)
    # sensor 24 mm high over a 50 mm lens: at distance d the view is 0.48 d high
    cam = demo._camera((width, height), demo.look_at((0.0, -4.6, 0.0), (0.0, 0.0, 0.0)),
                       lens=50.0, sensor_fit="VERTICAL", sensor_height=24.0)
    kinds = [("POINT", (2.0, -4.0, 3.0)), ("SUN", (-0.4, -1.0, 0.6)),
             ("POINT", (-3.0, -2.0, -1.0)), ("SUN", (0.7, -0.5, -0.5))][:lights]
    ls = []
    for i, (kind, v) in enumerate(kinds):
        M = demo.sun_matrix(v) if kind == "SUN" else demo.trs(v)
        ls.append(Light(name=f"L{i}", type=kind, matrix_world=M, intensity=0.5))
    return Scene(camera=cam, lights=ls, materials=[mat], objects=[ob])


def run_case(case):
    """In the child: build, evaluate (best of ``repeat``), report JSON on stdout."""
    os.environ["PHONG_STUDY_ACCEL"] = case.get("accel", "auto")
    from blender_phong import evaluate

    # load (or first compile) the kernels outside the timing: a process pays that once
    evaluate.evaluate(sphere_scene(200, 32, 24, 1, case["mode"]))
    sc = sphere_scene(case["triangles"], case["width"], case["height"], case["lights"],
                      case["mode"])
    best, stats = math.inf, None
    for _ in range(case.get("repeat", 2)):
        t0 = time.perf_counter()
        run = evaluate.evaluate(sc)
        took = time.perf_counter() - t0
        path = run.evaluator
        if took < best:             # keep the best run's figures, not the run: peak memory is
            best = took             # one evaluation's, as a user's process holds one
            stats = dict(covered=int(run.coverage.sum()), raster=run.timings["raster"],
                         shading=run.timings["shading"])
        del run
    out = dict(case, seconds=best, triangles_actual=int(len(sc.objects[0].triangles)),
               path=path, **stats,
               peak_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)
    print(json.dumps(out))


def spawn(case):
    proc = subprocess.run([sys.executable, os.path.abspath(__file__), "--child",
                           json.dumps(case)], capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise SystemExit(f"case {case} failed:\n{proc.stderr}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def machine():
    cpu = "unknown"
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if line.startswith(
                "model name"))
    except (OSError, StopIteration):
        pass
    mem = "unknown"
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            kb = int(next(line.split()[1] for line in f if line.startswith("MemTotal")))
        mem = f"{kb / 2**20:.1f} GiB"
    except (OSError, StopIteration):
        pass
    return (f"nproc {os.cpu_count()}, CPU {cpu}, RAM {mem}, Python {platform.python_version()}, "
            f"numpy {np.__version__}")


def cycles_time(case, repeat=5):
    """Cycles' study-render time of the case's scene: the scene file built by the add-on in a
    bpy child, one warm-up, then the best of ``repeat`` renders (the evaluator's figure is its
    best of as many: the same statistic on both sides). Returns (info, seconds)."""
    import tempfile

    from phong_cli import blender_runner

    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "scene.json")
        sphere_scene(case["triangles"], case["width"], case["height"], case["lights"],
                     case["mode"]).save(path)
        proc = blender_runner.run_script(
            os.path.join(os.path.dirname(os.path.abspath(__file__)), "cycles_same_scene.py"),
            [path, tmp, str(repeat)], capture=True, timeout=1800)
    if proc.returncode != 0:
        raise RuntimeError(f"Cycles run failed: {proc.stderr[-2000:]}")
    cy = json.loads(proc.stdout.strip().splitlines()[-1])
    return cy, float(np.min(cy["renders"]))


def line(r):
    px = r["width"] * r["height"]
    return (f"{r['width']:>5}x{r['height']:<5} {r['triangles_actual']:>7} tris "
            f"{r['lights']} light(s) {r['mode']:<8} {r['path'].split(' (')[0]:<12} "
            f"{r['seconds']:7.3f} s  "
            f"(raster {r['raster']:.3f}, shading {r['shading']:.3f})  "
            f"{px / r['seconds'] / 1e6:6.2f} Mpixel/s  peak {r['peak_mb']:7.0f} MB")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="only 1920x1080, 100k, phong, 4 lights")
    ap.add_argument("--modes", action="store_true",
                    help="only 1920x1080, 100k, 4 lights, every mode (the speed goals' cases)")
    ap.add_argument("--cycles", action="store_true",
                    help="also time Cycles (study settings, bpy) on the same scenes, per mode")
    ap.add_argument("--plot", metavar="PNG",
                    help="also draw the run's figures (needs matplotlib, the plots extra)")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        run_case(json.loads(args.child))
        return 0

    print(machine(), f"threads {threads()}, load {load()}")
    print("paths: numba (blender_phong.backend, the optional `fast` extra) and numpy; growth "
          "tables on the first")
    headline = dict(width=1920, height=1080, triangles=100_000, lights=4, mode="phong")
    cases = [headline]
    if not args.quick:
        cases = [dict(width=1920, height=1080, triangles=t, lights=4, mode=m)
                 for t in ((100_000,) if args.modes else (20_000, 100_000))
                 for m in ("flat", "gouraud", "phong")]
    print("-- 1920x1080, 4 lights, each mode" + (", against Cycles on the same scene"
                                                 if args.cycles else ""))
    ratios, headline_runs, pix, tri = [], [], [], []
    paths = ["numba", "numpy"] if have_numba() else ["numpy"]
    for c in cases:
        runs = [spawn(dict(c, accel=path, repeat=5 if args.cycles else 2)) for path in paths]
        cycles = None
        if args.cycles:
            cy, cycles = cycles_time(c)
        for path, r in zip(paths, runs):
            headline_runs.append(dict(r, accel=path, cycles=cycles))
            text = line(r)
            if cycles is not None:
                ratios.append((c, path, r["seconds"] / cycles))
                text += (f"  Cycles {cycles:.3f} s ({cy['blender']}): "
                         f"ratio {r['seconds'] / cycles:.2f}")
            print(text, flush=True)
    if not (args.quick or args.modes):
        print("-- growth with pixels (100k triangles, phong, 4 lights)")
        fast = paths[0]
        pix = [spawn(dict(headline, width=w, height=h, accel=fast, repeat=2)) for w, h in
               ((320, 240), (640, 480), (1280, 720), (1920, 1080), (3840, 2160))]
        for r in pix:
            print(line(r), flush=True)
        print("-- growth with triangles (1920x1080, phong, 4 lights; last: 3840x2160)")
        tri = [spawn(dict(headline, triangles=t, accel=fast, repeat=2))
               for t in (1_000, 10_000, 100_000, 1_000_000)]
        for r in tri:
            print(line(r), flush=True)
        big = spawn(dict(headline, width=3840, height=2160, triangles=1_000_000, accel=fast,
                         repeat=2))
        print(line(big), flush=True)
        for name, rs, key in (("pixels", pix, lambda r: r["width"] * r["height"]),
                              ("triangles", tri, lambda r: r["triangles_actual"])):
            x = np.array([key(r) for r in rs], dtype=float)
            y = np.array([r["seconds"] for r in rs])
            slope, icpt = np.polyfit(x, y, 1)
            resid = np.max(np.abs(y - (slope * x + icpt)) / y)
            print(f"linear fit in {name}: t = {icpt:.3f} s + {slope:.3e} s × {name}; "
                  f"worst relative residual {resid:.1%}")
        hd = [r for r in pix if r["width"] == 1920][0]
        print(f"memory goals: 1920x1080 100k peak {hd['peak_mb']:.0f} MB "
              f"({'<' if hd['peak_mb'] < 1024 else '>='} 1 GB); 3840x2160 1M peak "
              f"{big['peak_mb']:.0f} MB ({'<' if big['peak_mb'] < 2048 else '>='} 2 GB)")
    if args.plot:
        plot(args.plot, headline_runs, pix, tri, f"{machine()}, load {load()}")
        print(f"figure: {args.plot}")
    for path in paths:
        rs = [q for c, p, q in ratios if p == path and c["triangles"] == 100_000]
        # issue 21's goals: numpy (Blender's own Python) 0.5, the compiled path 0.25
        for goal in (0.5, 0.25) if path == "numba" else (0.5,):
            if rs:
                worst = max(rs)
                print(f"speed goal, {path} path (evaluator / Cycles <= {goal} at 1920x1080, "
                      f"100k, 4 lights, every mode): {'meets' if worst <= goal else 'misses'} "
                      f"(worst ratio {worst:.2f}); load {load()}")
    return 0


def plot(path, runs, pix, tri, caption):
    """Left: seconds per mode at 1920x1080 (each triangle count), both evaluator paths beside
    Cycles, with the goal (half of Cycles) marked; then growth with pixels and triangles."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b, c) = plt.subplots(1, 3, figsize=(16, 4.6))
    groups = sorted({(r["triangles"], r["mode"]) for r in runs}, key=lambda g: (g[0], g[1]))
    paths = sorted({r["accel"] for r in runs}, reverse=True)
    width = 0.8 / (len(paths) + 1)
    for k, (t, mode) in enumerate(groups):
        here = {r["accel"]: r for r in runs if (r["triangles"], r["mode"]) == (t, mode)}
        for j, p in enumerate(paths):
            a.bar(k + j * width, here[p]["seconds"], width, color=("C0", "C1")[j],
                  label=f"evaluator, {p}" if k == 0 else None)
        cyc = next(iter(here.values()))["cycles"]
        if cyc:
            a.bar(k + len(paths) * width, cyc, width, color="0.6",
                  label="Cycles (study settings)" if k == 0 else None)
            a.plot([k - width / 2, k + (len(paths) + 0.5) * width], [cyc / 2] * 2, "k--",
                   lw=1, label="goal: half of Cycles" if k == 0 else None)
    a.set_xticks([k + width * len(paths) / 2 for k in range(len(groups))])
    a.set_xticklabels([f"{m}\n{t // 1000}k" for t, m in groups])
    a.set_ylabel("seconds (1920x1080, 4 lights)")
    a.set_title("Evaluator against Cycles, same scene, same run")
    a.legend(fontsize=8)
    for ax, rs, key, what in ((b, pix, lambda r: r["width"] * r["height"], "pixels"),
                              (c, tri, lambda r: r["triangles_actual"], "triangles")):
        if not rs:
            continue
        x = np.array([key(r) for r in rs], dtype=float)
        y = np.array([r["seconds"] for r in rs])
        slope, icpt = np.polyfit(x, y, 1)
        ax.plot(x, y, "o", label="measured")
        ax.plot([0, x.max()], [icpt, icpt + slope * x.max()], "k--", lw=1,
                label=f"fit: {icpt:.2f} s + {slope * 1e6:.2f} s per million {what}")
        ax.legend(fontsize=8, loc="upper left")
        ax.set_xlim(left=0)
        ax.set_ylim(bottom=0)
        for xi, r in zip(x, rs):
            ax.annotate(f"{r['width']}x{r['height']}, {r['peak_mb']:.0f} MB", (xi, r["seconds"]),
                        fontsize=7, textcoords="offset points", xytext=(4, -11))
        ax.set_xlabel(what)
        ax.set_ylabel("seconds (labels: size, peak memory)")
    b.set_title("Growth with pixels (100k triangles, Phong)")
    c.set_title("Growth with triangles (1920x1080, Phong)")
    fig.suptitle(caption, fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def have_numba():
    import importlib.util

    return importlib.util.find_spec("numba") is not None


def load():
    """The 1-, 5- and 15-minute load averages (uptime), for the record beside the figures."""
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "unknown"


def threads():
    from blender_phong.evaluate import threads as t

    return t()


if __name__ == "__main__":
    sys.exit(main())
