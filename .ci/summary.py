"""Add up the pytest runs of `make test` (one JSON per venv, written by tests/conftest.py).

usage: python3 .ci/summary.py [--require-blender] [--real-blender=NAME] NAME=PATH [...]

Prints one line per run (with the peak resident memory of its pytest process and of the
largest child it waited for) and a closing ``total: N passed, N failed, N skipped`` line. Exits 1
when any run failed, errored, stopped early (no JSON), ran no test, or, with
``--require-blender``, ran no Blender test: a bpy-wheel test, or for the run named by
``--real-blender=NAME`` (the real-Blender tier), a real-Blender test. Standard library only: it
runs before any venv.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def main(argv: list[str]) -> int:
    require_blender = "--require-blender" in argv
    real = {a.split("=", 1)[1] for a in argv if a.startswith("--real-blender=")}
    runs = [a.split("=", 1) for a in argv if not a.startswith("--")]
    if not runs or any(len(r) != 2 for r in runs):
        print(__doc__.strip().splitlines()[2], file=sys.stderr)
        return 2

    totals = {"passed": 0, "failed": 0, "skipped": 0, "errors": 0}
    problems = []
    print("=" * 30 + " phong-study test summary " + "=" * 30)
    for name, path in runs:
        try:
            run = json.loads(Path(path).read_text())
        except (OSError, ValueError):
            print(f"{name}: no result (pytest stopped before its summary: see its output above)")
            problems.append(f"{name} has no result")
            continue
        for key in totals:
            totals[key] += run[key]
        ran = (f"{run.get('real_blender_ran', 0)} real-Blender tests ran" if name in real
               else f"{run['blender_ran']} Blender tests ran")
        memory = ""
        if "peak_rss_mb" in run:
            where = f" in {run['peak_rss_test']}" if run.get("peak_rss_test") else ""
            memory = (f", peak memory {run['peak_rss_mb']} MB{where} (largest child "
                      f"{run.get('peak_rss_children_mb', 0)} MB)")
        print(f"{name}: {run['environment']}: {run['passed']} passed, {run['failed']} failed, "
              f"{run['skipped']} skipped, {run['errors']} errors, "
              f"{ran} (pytest exit {run['exitstatus']}){memory}")
        if run["failed"] or run["errors"] or run["exitstatus"] not in (0, 5):
            problems.append(f"{name} failed (pytest exit {run['exitstatus']})")
        if run["passed"] + run["failed"] == 0:
            problems.append(f"{name} ran no test")
        if require_blender and name in real and run.get("real_blender_ran", 0) == 0:
            problems.append(f"{name} ran no real-Blender test")
        elif require_blender and name not in real and run["blender_ran"] == 0:
            problems.append(f"{name} ran no Blender test")

    for problem in problems:
        print(f"FAILED: {problem}")
    print(f"total: {totals['passed']} passed, {totals['failed'] + totals['errors']} failed, "
          f"{totals['skipped']} skipped")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
