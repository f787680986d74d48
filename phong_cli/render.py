"""``blender-phong render``: a study rendered by the add-on's headless entry
(``phong_study.headless``) in a Blender child process; and what every verb that starts Blender
shares (its options, the Blender it finds, Blender's own log).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path

from blender_phong import children, variants
from blender_phong.arguments import CLIError, check_render_request, out_folder, positive_int

#: What a headless child reports (``children.RESULT_ENV``) once the new study is in place.
COMMITTED = "committed"

#: What it reports, with the path, as soon as it has made its partial folder.
PARTIAL = "partial "


def add_render(sub):
    r = sub.add_parser("render", help="render a study in Blender (bpy in a child process): "
                       "writes OUT_DIR/render.exr, scene.json/.npz and render.json")
    r.add_argument("blend", nargs="?", metavar="SCENE.blend",
                   help="the .blend to render (or --demo NAME)")
    r.add_argument("--mode", choices=variants.MODE_NAMES, default="phong")
    r.add_argument("--backend", choices=variants.BACKEND_NAMES, default="nodes")
    r.add_argument("--engine", choices=variants.ENGINE_NAMES, default="cycles")
    r.add_argument("-o", "--output", required=True, metavar="OUT_DIR")
    r.add_argument("--demo", metavar="NAME", help="render a built-in demo scene instead")
    r.add_argument("--resolution", nargs=2, type=positive_int, metavar=("W", "H"))
    r.add_argument("--samples", type=positive_int, metavar="N",
                   help="anti-aliasing samples (a square: the evaluator supersamples a grid)")
    blender_options(r)
    r.set_defaults(func=cmd_render)


def blender_options(parser):
    parser.add_argument("--blender", metavar="PATH",
                        help="a Blender program to run (default: $PHONG_STUDY_BLENDER, else the "
                        "bpy wheel of this Python)")
    parser.add_argument("--verbose", action="store_true",
                        help="show Blender's own log (render progress, warnings) and every render "
                        "setting; by default the log goes to OUT/blender.log")


def blender_log(args):
    """Where the Blender child writes its own log: a temporary file (None with --verbose: the
    terminal). :func:`keep_log` moves it into the output folder afterwards; a refused render
    leaves no folder, so the log cannot start there."""
    if args.verbose:
        return None
    handle, path = tempfile.mkstemp(prefix="phong-study-blender-", suffix=".log")
    os.close(handle)
    return Path(path)


def keep_log(code, log, out_dir, failed=False):
    """Blender's log into ``out_dir/blender.log`` when there is a render to go with it (exit 0
    or 1); after Blender failed (``failed``: the one line names the log) it stays where it is,
    if it holds anything; after a refusal (2) or a signal (``code`` None: the earlier study
    stays as it was) it goes."""
    if log is None or not log.exists():
        return
    if code in (0, 1) and Path(out_dir).is_dir():
        shutil.move(str(log), str(Path(out_dir) / "blender.log"))
    elif not (failed and log.stat().st_size):
        log.unlink()


def check_blender(args):
    """The Blender to run: a program (--blender, $PHONG_STUDY_BLENDER) or the bpy wheel.
    Raises BlenderNotFound / CLIError saying what to install or set."""
    from .blender_runner import blender_program, bpy_python

    if blender_program(args.blender) is not None:
        return
    python = bpy_python()  # BlenderNotFound says how to install bpy
    if shutil.which(python) is None:
        raise CLIError(f"{python}: the Python to run Blender in does not exist or cannot run "
                       f"(check $PHONG_STUDY_BPY_PYTHON)")


def check_addon_entry(module_file, what):
    """The add-on's entry ``module_file`` (``headless.py``) must be installed (pip) or in this
    checkout. Checked by file, not by import: importing the add-on package here would import
    bpy into this (OpenImageIO) process."""
    from .blender_runner import BlenderNotFound, addon_init

    try:
        init = addon_init()
    except BlenderNotFound:
        init = None
    if init is None or not (init.parent / module_file).is_file():
        raise CLIError(f"{what} is not installed: `pip install -e .` from the repository "
                       f"installs it")


def cmd_render(args):
    from .blender_runner import BlenderFailed, finished, run_module

    check_render_request(args.blend, args.demo, args.backend, args.engine, args.resolution,
                         args.samples)
    check_blender(args)
    out = out_folder(args.output, create=False)  # the child makes it, once nothing is refused
    check_addon_entry("headless.py", "the add-on's headless entry (phong_study.headless)")
    child = [] if args.blend is None else [str(Path(args.blend).resolve())]
    child += ["--mode", args.mode, "--backend", args.backend, "--engine", args.engine,
              "-o", str(out.resolve())]
    if args.demo is not None:
        child += ["--demo", args.demo]
    if args.resolution is not None:
        child += ["--resolution", str(args.resolution[0]), str(args.resolution[1])]
    if args.samples is not None:
        child += ["--samples", str(args.samples)]
    if args.verbose:
        child += ["--verbose"]
    existed = out.is_dir()
    code = None  # stays None when stopped
    failed = False
    reported = ()
    log = blender_log(args)
    try:
        with _private_temp_folder():
            try:
                proc = run_module("phong_study.headless", child, blender=args.blender, log=log)
            except children.Stopped as stop:
                reported = stop.reported
                after = (f"after the new study was complete in {out}"
                         if COMMITTED in stop.reported else
                         f"the Blender render was ended too, and {out} is as it was")
                raise children.Stopped(stop.signum, after) from None
        reported = proc.reported
        try:
            code = finished(proc, log)
            if code == 0 and COMMITTED not in proc.reported:
                raise BlenderFailed(f"{proc.args[0]} ended with exit status 0 but wrote no "
                                    f"study into {out}")
        except BlenderFailed:
            failed = True
            raise
    finally:
        if code != 0:
            _remove_partial_render(out, existed, reported)
        keep_log(code, log, out, failed)
    return code


@contextlib.contextmanager
def _private_temp_folder():
    """A temp folder of its own for the Blender child (``TMPDIR``), removed afterwards however
    the child ended: Blender puts its session folder (``blender_*``) and render buffers there,
    and a child killed mid-render cannot remove them itself."""
    folder = tempfile.mkdtemp(prefix="phong-study-render-")
    saved = os.environ.get("TMPDIR")
    os.environ["TMPDIR"] = folder
    try:
        yield folder
    finally:
        if saved is None:
            os.environ.pop("TMPDIR", None)
        else:
            os.environ["TMPDIR"] = saved
        shutil.rmtree(folder, ignore_errors=True)


def _remove_partial_render(out, existed, reported):
    """After a refused, failed or interrupted render: the partial folders the child reported
    making in ``out`` (its files move out of them only when all are written; a child killed
    outright leaves its folder behind), and ``out`` itself when it did not exist before and is
    left empty. Only folders directly inside ``out``: nothing else is ever removed."""
    if not out.is_dir():
        return
    inside = out.resolve()
    for line in reported:
        if line.startswith(PARTIAL):
            partial = Path(line[len(PARTIAL):])
            if partial.parent == inside and partial.is_dir() and not partial.is_symlink():
                shutil.rmtree(partial, ignore_errors=True)
    if not existed and not any(out.iterdir()):
        out.rmdir()
