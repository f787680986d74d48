"""Live viewport speed in a real Blender GUI: from a light move to the updated frame in Material
Preview, per shading mode, at 20k and 100k triangles (figures in docs/performance.md).

    .venv311/bin/python benchmarks/live_viewport.py [--triangles 20000 100000] [--size 1600x1000]

Runs the real Blender of the real-Blender tier (the chroot ``.ci/real-blender`` builds, or
``$PHONG_REAL_BLENDER``) on a virtual screen (Xvfb: Mesa's software OpenGL, llvmpipe), with the
extension installed from the zip; benchmarks/live_viewport_session.py does the timing inside.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tools.real_blender import RealBlenderError, with_extension  # noqa: E402


def _cpu():
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--triangles", type=int, nargs="+", default=[20000, 100000])
    p.add_argument("--size", default="1600x1000", help="the virtual screen (default 1600x1000)")
    p.add_argument("--json", type=Path, help="also write the results here")
    args = p.parse_args(argv)
    try:
        with with_extension() as (rb, env):
            out = rb.work / "live" / "live.json"
            out.parent.mkdir()
            session = rb.path(rb.work / "project" / "benchmarks" / "live_viewport_session.py")
            load_before = os.getloadavg()
            proc = rb.gui([rb.blender, "--python", session, "--", rb.path(out),
                           *map(str, args.triangles)], env=env, size=args.size, timeout=3600)
            load_after = os.getloadavg()
            if not out.is_file():
                print(proc.stdout[-3000:], proc.stderr[-3000:], file=sys.stderr)
                return 1
            result = json.loads(out.read_text())
    except RealBlenderError as exc:
        print(f"live_viewport: {exc}", file=sys.stderr)
        return 2
    print(f"machine: nproc {os.cpu_count()}, CPU {_cpu()}; load average before "
          f"{load_before[0]:.2f}, after {load_after[0]:.2f}")
    print(f"Blender {result['blender']} ({rb.kind}), GL: {result['renderer']}, viewport "
          f"{result['viewport'][0]}x{result['viewport'][1]} px, Material Preview, camera view")
    print(f"{'triangles':>10} {'mode':8} {'move→frame':>11} {'depsgraph':>10} {'sustained':>10}")
    for run in result["runs"]:
        print(f"{run['triangles']:>10} {run['mode']:8} {run['latency_ms']:>8.0f} ms "
              f"{run['depsgraph_ms']:>7.1f} ms {run['sustained_fps']:>6.1f} fps")
    if args.json:
        args.json.write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
