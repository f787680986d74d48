"""Benchmark of grading a class: 30 submissions of one handout at 640×480, with diagnosis.

    python benchmarks/bench_grading.py                 # the class of record
                                                       # (docs/performance.md#grading-a-class)
    python benchmarks/bench_grading.py --failing 30    # every submission failing
    python benchmarks/bench_grading.py --workers 2     # two submissions at a time (threads)

The handout is the ``ellipsoid`` demo (three objects, two lights, flat and per-pixel Phong) at
640×480. The class: ``--failing`` submissions (default 10) each made with one catalogued
mistake (the evaluator's own image of it, in turn through the catalogue, written as 8-bit sRGB
PNG; every third as linear EXR), the rest correct PNG/EXR/PFM files. Everything is written
before the clock starts. Timed, in this one process as ``blender-phong grade`` of each file in
turn would do it with a shared handout: loading the handout, its evaluation, each grade (the
verdict; on FAIL the diagnosis, the catalogue's images computed at the first failure and
reused). Prints one line per stage and the total against the goal (30 s on 2 cores), and a
JSON line for docs/performance.md.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--students", type=int, default=30)
    p.add_argument("--failing", type=int, default=10)
    p.add_argument("--resolution", nargs=2, type=int, default=(640, 480))
    p.add_argument("--workers", type=int, default=1,
                   help="grade this many submissions at once (threads sharing the handout)")
    p.add_argument("--plot", metavar="PNG", help="write the per-submission times as a figure")
    args = p.parse_args(argv)
    from blender_phong import demo, diagnosis, grading, handout, imageio
    from blender_phong.evaluate import evaluate

    work = Path(tempfile.mkdtemp(prefix="bench-grading-"))
    folder = work / "handout"
    handout.write_handout(demo.build("ellipsoid", tuple(args.resolution)), folder,
                          reference=False)
    # the submissions, made before the clock starts (a fresh handout object makes them)
    maker = handout.load_handout(folder)
    reference = evaluate(maker.scene)
    correct = reference.image
    # the mistakes this scene shows (an invisible one, specular-unlit here, passes rightly)
    models = [m for m in diagnosis.CATALOGUE if (m.applies is None or m.applies(maker.scene))
              and abs(diagnosis.expected(maker, m).image - correct).max() > 0.01]
    files = []
    for i in range(args.students):
        if i < args.failing:
            m = models[i % len(models)]
            image = diagnosis.expected(maker, m).image
            name, made = f"s{i:02d}-{m.name}", m.name
        else:
            image, name, made = correct, f"s{i:02d}-correct", None
        if i % 3 == 2:
            path = work / f"{name}.exr"
            imageio.write_exr(path, image)
        elif i % 5 == 4 and i >= args.failing:
            path = work / f"{name}.pfm"
            handout.write_pfm(path, image)
        else:
            path = work / f"{name}.png"
            imageio.write_png(path, image)
        files.append((path, made))
    del maker

    t0, c0 = time.perf_counter(), time.process_time()
    h = handout.load_handout(folder)
    t_load = time.perf_counter() - t0
    t1 = time.perf_counter()
    grading.evaluation_of(h)
    t_eval = time.perf_counter() - t1
    rows = []
    def one(job):
        path, made = job
        t = time.perf_counter()
        g = grading.grade_image(h, path)
        return path, made, g, time.perf_counter() - t

    if args.workers > 1:
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(args.workers) as pool:
            results = list(pool.map(one, files))
    else:
        results = [one(job) for job in files]
    wrong = []
    for path, made, g, secs in results:
        rows.append((path.name, g.verdict, g.diagnosis.name if g.diagnosis else "", secs))
        d = g.diagnosis
        if (made is None) != g.passed or (d is not None and made != d.name
                                           and made not in d.also):
            wrong.append(path.name)
    total, cpu = time.perf_counter() - t0, time.process_time() - c0
    for name, verdict, diag, secs in rows:
        print(f"  {name:34s} {verdict} {diag:28s} {secs:6.2f} s")
    fails = [r[3] for r in rows if r[1] == "FAIL"]
    passes = [r[3] for r in rows if r[1] == "PASS"]
    w, hgt = args.resolution
    print(f"handout load {t_load:.2f} s, evaluation {t_eval:.2f} s")
    print(f"grades: {len(passes)} PASS (mean {sum(passes) / max(len(passes), 1):.3f} s), "
          f"{len(fails)} FAIL with diagnosis (first {fails[0] if fails else 0:.2f} s, "
          f"mean {sum(fails) / max(len(fails), 1):.2f} s)")
    print(f"class of {len(files)} at {w}x{hgt}: {total:.1f} s wall, {cpu:.1f} s CPU (goal 30 s "
          f"on 2 cores; load average {os.getloadavg()[0]:.1f}); "
          f"verdicts or diagnoses not the mistake made: {len(wrong)} {wrong or ''}")
    load = os.getloadavg()
    print(json.dumps({"students": len(files), "failing": len(fails), "width": w,
                      "height": hgt, "total_s": round(total, 2), "cpu_s": round(cpu, 2),
                      "load_s": round(t_load, 3),
                      "evaluation_s": round(t_eval, 3),
                      "fail_mean_s": round(sum(fails) / max(len(fails), 1), 3),
                      "pass_mean_s": round(sum(passes) / max(len(passes), 1), 3),
                      "wrong_diagnoses": len(wrong), "workers": args.workers,
                      "cpus": os.cpu_count(),
                      "loadavg": [round(x, 2) for x in load], "accel": reference.evaluator,
                      "python": sys.version.split()[0], "machine": platform.machine()}))
    if args.plot:
        _plot(args.plot, rows, total, cpu, w, hgt)
    return 0 if total < 30 and not wrong else 1


def _plot(path, rows, total, cpu, w, h):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 3.2), dpi=100)
    colours = ["#d62728" if r[1] == "FAIL" else "#2ca02c" for r in rows]
    ax.bar(range(len(rows)), [r[3] for r in rows], color=colours)
    ax.set_xticks(range(len(rows)))
    ax.set_xticklabels([r[2] or "ok" for r in rows], rotation=75, fontsize=6)
    ax.set_ylabel("seconds (wall)")
    ax.set_title(f"grading {len(rows)} submissions at {w}x{h}: {total:.1f} s wall, "
                 f"{cpu:.1f} s CPU (red: FAIL + diagnosis, green: PASS)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path)


if __name__ == "__main__":
    sys.exit(main())
