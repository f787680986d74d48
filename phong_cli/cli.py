"""``blender-phong``: the core's command line (``blender_phong.cli``: evaluate, compare, verify,
the evaluator's demos, handout, grade, explain) with the verbs that drive Blender.

Exit codes and messages are the core's (its :func:`blender_phong.cli.main` runs every verb): 0
success / PASS, 1 FAIL (a verdict, only a verdict), 2 anything else, always with one line. A
Blender child that is not Blender or dies is :class:`BlenderFailed`, no Blender at all
:class:`BlenderNotFound`: both bad input, exit 2.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
from collections.abc import Sequence

from blender_phong import children, grade_cli
from blender_phong import cli as core
from blender_phong.arguments import CLIError

from . import demos, handout, render
from .blender_runner import BlenderFailed, BlenderNotFound


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``blender-phong``; returns the exit code (the console script passes it to
    sys.exit)."""
    return core.main(argv, verbs=VERBS, handled=(BlenderNotFound, BlenderFailed))


def build_parser():
    return core.build_parser(VERBS)


def add_bench(sub):
    b = sub.add_parser("bench", help="the accuracy-versus-time study: error against the exact "
                       "sphere and render time of flat, Gouraud and Phong over tessellation, "
                       "backends and engines (`blender-phong bench --help`)", add_help=False)
    b.add_argument("bench_args", nargs=argparse.REMAINDER)
    b.set_defaults(func=cmd_bench, passthrough="bench_args")


def cmd_bench(args):
    """Run the bench (``python -m phong_bench``) with the arguments given after ``bench``.

    The bench is an application on top of the core, shipped with the repository but not with
    the extension, so it runs by module name in a child process, as ``render`` runs the
    add-on's headless entry.
    """
    if importlib.util.find_spec("phong_bench") is None:
        raise CLIError("the bench (phong_bench) is not installed: `pip install -e .` from the "
                       "repository installs it")
    argv = list(args.bench_args)
    # the top-level parser takes --progress/--no-progress wherever they stand: hand them on
    if args.progress is True and "--progress" not in argv:
        argv.append("--progress")
    elif args.progress is False and "--no-progress" not in argv:
        argv.append("--no-progress")
    # its own process group, ended with this one (a signal: one line, exit 2)
    code = children.run([sys.executable, "-m", "phong_bench", *argv]).returncode
    if code not in (0, 2):  # the bench has no verdict: 1 would read as a FAIL
        raise CLIError(f"the bench (python -m phong_bench) ended with "
                       f"{_status(code)} before it finished")
    return code


def _status(code):
    return (f"signal {children.signal_name(-code)}" if code < 0 else f"exit status {code}")


#: Every subcommand of ``blender-phong``, in the order of ``--help``.
VERBS = (core.add_evaluate, core.add_compare, render.add_render, core.add_verify,
         demos.add_demo, add_bench, handout.add_handout, grade_cli.add_grade,
         grade_cli.add_explain)


if __name__ == "__main__":
    sys.exit(main())
