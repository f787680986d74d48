"""``blender-phong bench`` (also ``python -m phong_bench``): the accuracy-versus-time study.

The sweep: a smooth icosphere at several tessellation levels (20 · 4^s triangles) × the three
shading modes × Blender configurations (nodes/Cycles, osl/Cycles, nodes/EEVEE) × exponents, at
one resolution, plus the evaluator itself as a configuration that needs no Blender. Every cell
is compared with the exact sphere over the pixels both cover: RMSE and max over all channels,
and the share of pixels whose largest channel error exceeds 1/255 (one 8-bit display step).
Method, figures and plots: docs/accuracy-vs-time.md.
"""

from __future__ import annotations

import sys

from blender_phong.arguments import CLIError, one_line

from .plan import PROG, BenchError, make_plan
from .report import print_summary, write_outputs
from .runner import replot, run


def main(argv=None):
    """Entry of ``blender-phong bench``; returns the exit code (2: bad input or failed run)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["--"]:  # `blender-phong bench -- --quick`: the verb passes the rest on
        argv = argv[1:]
    try:
        plan = make_plan(argv)
        rows, summary = replot(plan) if plan.replot else run(plan)
        summary["out"] = str(plan.out)
        write_outputs(plan, rows, summary)
    except SystemExit as exc:  # --help
        return exc.code if isinstance(exc.code, int) else 0
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except (BenchError, CLIError, OSError, MemoryError) as exc:
        print(f"{PROG}: error: {one_line(exc)}", file=sys.stderr)
        return 2
    print_summary(rows, summary)
    return 0


if __name__ == "__main__":
    sys.exit(main())
