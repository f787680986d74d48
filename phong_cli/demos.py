"""``blender-phong demo NAME``: a classroom demo (``demo_scenes/NAME.py``, run in Blender), or
else one of the evaluator's built-in scenes (the core's own ``demo`` verb)."""

from __future__ import annotations

import os
from pathlib import Path

from blender_phong import children
from blender_phong import cli as core
from blender_phong.arguments import CLIError, out_folder

from .render import blender_log, blender_options, check_blender, keep_log

#: The checkout's classroom demos, beside this package (an editable install).
CHECKOUT_DEMOS = Path(__file__).resolve().parent.parent / "demo_scenes"


def add_demo(sub):
    d = core.add_demo(sub, help="run a classroom demo (demo_scenes/NAME.py in Blender): "
                      "labelled images, each study render verified; or evaluate a built-in "
                      "evaluator scene (ellipsoid, modes, ortho) without Blender")
    d.add_argument("--slides", action="store_true", help="classroom demos: renders twice the "
                   "size, labels readable from the back of a room")
    d.add_argument("--no-labels", action="store_true", help="classroom demos: no text on the "
                   "sheet")
    blender_options(d)
    d.set_defaults(func=cmd_demo)


def cmd_demo(args):
    """A classroom demo script when one is called NAME, else a built-in evaluator scene."""
    from blender_phong import demo

    scripts = demo_scripts()
    if args.name in scripts:
        return run_demo_script(scripts[args.name], Path(args.output), args.resolution, args)
    if args.name in demo.NAMES:
        return core.run_demo(args.name, Path(args.output), args)
    raise CLIError(f"unknown demo {args.name!r}: classroom demos (Blender) are "
                   f"{', '.join(scripts) or 'not found (see $PHONG_STUDY_DEMOS)'}; evaluator "
                   f"scenes are {', '.join(demo.NAMES)}")


def demo_scripts():
    """The classroom demos, {name: path of demo_scenes/NAME.py}. The folder is
    ``$PHONG_STUDY_DEMOS`` or the checkout's ``demo_scenes/``; files starting with ``_`` are
    helpers, not demos."""
    folder = os.environ.get("PHONG_STUDY_DEMOS")
    folder = Path(folder) if folder else CHECKOUT_DEMOS
    if not folder.is_dir():
        return {}
    return {p.stem: p for p in sorted(folder.glob("*.py")) if not p.name.startswith("_")}


def run_demo_script(script, out_dir, resolution, args):
    """Run ``script`` in Blender (a bpy child process, or the --blender program), as ``blender
    --python script -- --out DIR`` would; its output streams through. Returns its exit code
    (0 all verified, 1 a verification failed, 2 bad input)."""
    from .blender_runner import BlenderFailed, finished, run_script

    check_blender(args)
    out_dir = out_folder(out_dir)
    child = ["--", "--out", str(out_dir.resolve())]
    if resolution is not None:
        child += ["--resolution", str(resolution[0]), str(resolution[1])]
    child += ["--slides"] * args.slides + ["--no-labels"] * args.no_labels
    log = blender_log(args)
    code = None  # stays None when stopped
    failed = False
    try:
        try:
            proc = run_script(script, child, blender=args.blender, log=log)
        except children.Stopped as stop:
            raise children.Stopped(stop.signum, f"the demo in Blender was ended too; the "
                                   f"images it finished are in {out_dir}") from None
        try:
            code = finished(proc, log)
        except BlenderFailed:
            failed = True
            raise
    finally:
        keep_log(code, log, out_dir, failed)
    return code
