"""Benchmark of grading a class: ``blender-phong grade HANDOUT SUBMISSIONS/ -o REPORT/``.

Makes a class (tests/class_submissions.py: a handout of the ``modes`` demo at 640×480 and 30
submissions, 24 correct as float EXR or 8-bit sRGB PNG and 6 with catalogued mistakes, which
the grader diagnoses), then times the whole command as a user runs it (a child process: the
report with its images, FLIP and traces included), best of ``--repeat``. Prints the machine,
the load before and after (``uptime``), each run's wall-clock and CPU seconds, and the
command's own stage timings. Figures are recorded in docs/performance.md.

    python benchmarks/bench_class.py               # 30 submissions at 640x480, best of 3
    python benchmarks/bench_class.py --threads 1   # one submission at a time
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))


def uptime():
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    except OSError:
        return "uptime: not available"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--students", type=int, default=30)
    ap.add_argument("--resolution", nargs=2, type=int, default=(640, 480), metavar=("W", "H"))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--threads", type=int, help="$PHONG_STUDY_THREADS for the grade")
    ap.add_argument("--keep", metavar="DIR", help="keep the class and its report here")
    args = ap.parse_args(argv)

    from class_submissions import make_class

    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="bench-class-"))
    try:
        handout, subs, what = make_class(work, n=args.students, size=tuple(args.resolution),
                                         broken=False)
        wrong = sum(k not in ("exr", "png") for k in what.values())
        exe = Path(sys.executable).with_name("blender-phong")
        env = dict(os.environ)
        if args.threads:
            env["PHONG_STUDY_THREADS"] = str(args.threads)
        print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
              f"Python {platform.python_version()}")
        print(f"class: {len(what)} submissions at {args.resolution[0]}x{args.resolution[1]}, "
              f"{wrong} with a catalogued mistake")
        print(f"load before: {uptime()}")
        runs = []
        for i in range(args.repeat):
            report = work / f"report{i}"
            shutil.rmtree(report, ignore_errors=True)
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            t = time.perf_counter()
            proc = subprocess.run([str(exe), "grade", str(handout), str(subs), "-o",
                                   str(report)], capture_output=True, text=True, env=env)
            wall = time.perf_counter() - t
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
            if proc.returncode not in (0, 1):
                print(proc.stderr, file=sys.stderr)
                return 2
            doc = json.loads((report / "grades.json").read_text())
            diagnosed = sum(s["diagnosis_matches"] is True for s in doc["students"])
            runs.append({"wall_s": round(wall, 2), "cpu_s": round(cpu, 2),
                         "counts": doc["counts"], "diagnosed": diagnosed,
                         "stages_s": doc["timings"]})
            print(f"run {i + 1}: {wall:.2f} s wall, {cpu:.2f} s CPU; {doc['counts']}, "
                  f"{diagnosed} diagnosed; stages (summed over threads) {doc['timings']}")
        print(f"load after: {uptime()}")
        best = min(runs, key=lambda r: r["wall_s"])
        print(json.dumps({"students": len(what), "resolution": list(args.resolution),
                          "threads": args.threads, "best": best, "runs": runs}))
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
