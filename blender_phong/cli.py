"""``blender-phong``: evaluate scenes, compare renders, render and verify studies headless.

Exit codes: 0 success / within tolerance, 1 outside tolerance (compare, verify: a verdict, and
only a verdict), 2 anything else. Every bad input (docs/bad-input.md: a missing or malformed
file, a value past its bound, an output over an input, no Blender, ...) is one line on stderr,
``blender-phong: error: <what>``, never a traceback, and every check runs before anything is
written or rendered; so are a signal (SIGINT, SIGTERM, SIGHUP: ``children``), a closed stdout,
a Blender child that is not Blender or dies. Anything else is a bug: one line saying so, exit
2, and its traceback in a file the line names.

OpenImageIO is imported inside the verbs that read or write images, so ``--help`` and
``render`` (which only starts a Blender child process) never load it.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import importlib.util
import json
import os
import shutil
import signal
import sys
import tempfile
import time
import traceback
from pathlib import Path

import numpy as np

from . import __version__, children, limits, variants
from .arguments import (
    CLIError,
    Parser,
    check_render_request,
    one_line,
    out_folder,
    positive_int,
    remove_made,
    tolerance,
)

PROG = "blender-phong"


def _handled_errors():
    """The error types that mean bad input: the project's own, OSError and MemoryError."""
    from .blender_runner import BlenderFailed, BlenderNotFound
    from .scene import SceneError

    types = [CLIError, SceneError, BlenderNotFound, BlenderFailed, OSError, MemoryError]
    for module, names in (("blender_phong.imageio", ("ImageError",)),
                          ("blender_phong.compare", ("CompareError",)),
                          ("blender_phong.evaluate", ("ResolutionTooLarge",))):
        mod = sys.modules.get(module)  # only modules a verb imported can have raised
        types += [getattr(mod, n) for n in names if isinstance(getattr(mod, n, None), type)]
    return tuple(types)


def main(argv=None):
    """Run the CLI; returns the exit code (the console script passes it to sys.exit)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        parser = build_parser()
        # bench parses its own options; argparse's REMAINDER misses leading "--flags"
        args, extra = parser.parse_known_args(argv)
        if getattr(args, "command", None) == "bench":
            args.bench_args = extra + list(args.bench_args)
        elif getattr(args, "command", None) == "explain" and extra \
                and not any(x.startswith("-") for x in extra):
            args.paths += extra  # IMAGE after --pixel X Y (argparse does not intermix)
        elif extra:
            parser.error(f"unrecognized arguments: {' '.join(extra)}")
        if args.command is None:
            raise CLIError(f"choose a command: evaluate, compare, render, verify, demo, bench, "
                           f"handout, grade or explain "
                           f"(see `{PROG} --help`)")
        # numpy's floating-point warnings are the evaluator's own business (it computes 1/|n|
        # under a mask for zero normals, for one): a user gets the one line or the result,
        # and every accepted input gives a finite image (docs/bad-input.md, the property tests)
        with np.errstate(all="ignore"), children.stop_on_signals():
            code = int(args.func(args) or 0)
            sys.stdout.flush()  # a closed pipe shows here, not in Python's exit
        return code
    except SystemExit as exc:  # --help and --version
        try:
            sys.stdout.flush()
        except BrokenPipeError:
            return _closed_stdout()
        return exc.code if isinstance(exc.code, int) else 0
    except (children.Stopped, KeyboardInterrupt) as exc:
        remove_made()
        if not isinstance(exc, children.Stopped):  # Ctrl-C before the handlers were set
            exc = children.Stopped(signal.SIGINT)
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        return _closed_stdout()
    except Exception as exc:
        if not isinstance(exc, _handled_errors()):
            return _internal_error(exc)
        remove_made()  # a refused or failed command leaves no empty folder behind
        print(f"{PROG}: error: {one_line(exc)}", file=sys.stderr)
        return 2


def _closed_stdout():
    """A closed stdout (``blender-phong verify DIR | head -1``): one line, exit 2."""
    _quiet_stdout()
    print(f"{PROG}: error: stdout was closed (a closed pipe) before all output was written; "
          f"the rest of it is lost", file=sys.stderr)
    return 2


def _quiet_stdout():
    """After a closed pipe: stdout goes to /dev/null, so what Python still holds for it does
    not fail again at exit ("Exception ignored ... BrokenPipeError"). Only the process's real
    stdout (a test's captured one is left alone)."""
    if sys.stdout is not sys.__stdout__:
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass
    finally:
        os.close(devnull)


def _internal_error(exc):
    """A bug, not bad input: one line saying so (exit 2, never FAIL's 1) and the traceback in
    a file for the report."""
    remove_made()
    try:
        handle, path = tempfile.mkstemp(prefix=f"{PROG}-bug-", suffix=".txt")
        with os.fdopen(handle, "w", encoding="utf-8") as f:
            f.write("".join(traceback.format_exception(exc)))
        where = f"its traceback is in {path}"
    except OSError:
        where = "its traceback could not be saved"
    print(f"{PROG}: error: internal error (a bug in {PROG}, not in your input): "
          f"{type(exc).__name__}: {one_line(exc)}; {where}: please report it", file=sys.stderr)
    return 2


# ---------------------------------------------------------------------------------------------
# the parser


def build_parser():
    p = Parser(prog=PROG, description="Phong Study: evaluate the lecture's Phong model and "
                "check Blender renders against it. Exit 0 ok, 1 outside tolerance, 2 anything else "
                "(bad input, a signal, a closed pipe, no Blender).")
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    bar = p.add_mutually_exclusive_group()
    bar.add_argument("--progress", dest="progress", action="store_true", default=None,
                     help="always show progress bars (default: only on a terminal)")
    bar.add_argument("--no-progress", dest="progress", action="store_false",
                     help="never show progress bars")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    e = sub.add_parser("evaluate", help="evaluate a scene: write the reference image (with "
                       "ambient/diffuse/specular AOV channels)")
    e.add_argument("scene", metavar="SCENE.json")
    e.add_argument("-o", "--output", required=True, metavar="REF.exr",
                   help="output image: .exr (float, with AOVs) or .png (8-bit sRGB preview)")
    e.set_defaults(func=cmd_evaluate)

    c = sub.add_parser("compare", help="compare a render with the evaluator (exit 0 within "
                       "tolerance, 1 outside, 2 bad input)")
    c.add_argument("render", metavar="RENDER.exr")
    c.add_argument("scene", metavar="SCENE.json")
    _compare_options(c, report_help="write report.json and the heat-map diff.png here; when "
                     "the render fails also render.png and reference.png")
    c.set_defaults(func=cmd_compare)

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
    _blender_options(r)
    r.set_defaults(func=cmd_render)

    v = sub.add_parser("verify", help="compare OUT_DIR/render.exr with the evaluation of "
                       "OUT_DIR/scene.json; report in OUT_DIR/verify/")
    v.add_argument("out_dir", metavar="OUT_DIR")
    _compare_options(v, report_help="report folder (default OUT_DIR/verify)")
    v.set_defaults(func=cmd_verify)

    d = sub.add_parser("demo", help="run a classroom demo (demo_scenes/NAME.py in Blender): "
                       "labelled images, each study render verified; or evaluate a built-in "
                       "evaluator scene (ellipsoid, modes, ortho) without Blender")
    d.add_argument("name", metavar="NAME")
    d.add_argument("-o", "--output", required=True, metavar="DIR")
    d.add_argument("--resolution", nargs=2, type=positive_int, metavar=("W", "H"))
    d.add_argument("--slides", action="store_true", help="classroom demos: renders twice the "
                   "size, labels readable from the back of a room")
    d.add_argument("--no-labels", action="store_true", help="classroom demos: no text on the "
                   "sheet")
    _blender_options(d)
    d.set_defaults(func=cmd_demo)

    b = sub.add_parser("bench", help="the accuracy-versus-time study: error against the exact "
                       "sphere and render time of flat, Gouraud and Phong over tessellation, "
                       "backends and engines (`blender-phong bench --help`)", add_help=False)
    b.add_argument("bench_args", nargs=argparse.REMAINDER)
    b.set_defaults(func=cmd_bench)
    from . import grade_cli

    grade_cli.add_parsers(sub)  # handout, grade, explain
    return p


def _blender_options(parser):
    parser.add_argument("--blender", metavar="PATH",
                        help="a Blender program to run (default: $PHONG_STUDY_BLENDER, else the "
                        "bpy wheel of this Python)")
    parser.add_argument("--verbose", action="store_true",
                        help="show Blender's own log (render progress, warnings) and every render "
                        "setting; by default the log goes to OUT/blender.log")


def _blender_log(args):
    """Where the Blender child writes its own log: a temporary file (None with --verbose: the
    terminal). :func:`_keep_log` moves it into the output folder afterwards; a refused render
    leaves no folder, so the log cannot start there."""
    if args.verbose:
        return None
    handle, path = tempfile.mkstemp(prefix="phong-study-blender-", suffix=".log")
    os.close(handle)
    return Path(path)


def _keep_log(code, log, out_dir, failed=False):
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


def _check_blender(args):
    """The Blender to run: a program (--blender, $PHONG_STUDY_BLENDER) or the bpy wheel.
    Raises BlenderNotFound / CLIError saying what to install or set."""
    from .blender_runner import blender_program, bpy_python

    if blender_program(args.blender) is not None:
        return
    python = bpy_python()  # BlenderNotFound says how to install bpy
    if shutil.which(python) is None:
        raise CLIError(f"{python}: the Python to run Blender in does not exist or cannot run "
                       f"(check $PHONG_STUDY_BPY_PYTHON)")


def _compare_options(parser, report_help):
    parser.add_argument("--tol", type=tolerance, metavar="T",
                        help="max abs error per pixel (default from the scene's render.engine: "
                        "cycles 1e-4, eevee 2e-3)")
    parser.add_argument("--report", metavar="DIR", help=report_help)
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    parser.add_argument("--reference-exr", action="store_true",
                        help="also write the evaluator's float image with its AOVs, "
                        "reference.exr, into the report folder (beside its PNG)")


# ---------------------------------------------------------------------------------------------
# helpers


def _progress(args, label):
    from .progress import Progress

    return Progress(label, enabled=args.progress)


def _load_scene(path):
    """Load a scene and refuse, before any image is read or allocated, one whose resolution
    would not fit in memory."""
    from .evaluate import check_memory
    from .scene import Scene

    scene = Scene.load(path)
    check_memory(scene)
    return scene


def _check_size(render, scene, render_path, scene_path):
    from .compare import CompareError

    if tuple(render.size) != tuple(scene.camera.size):
        rw, rh = render.size
        sw, sh = scene.camera.size
        raise CompareError(f"{render_path} is {rw}x{rh} pixels but {scene_path} renders "
                           f"{sw}x{sh}: the render and the scene files do not belong together")


def _compare_and_report(args, render, scene, render_path, scene_path, report_dir, extra=None):
    """Evaluate and compare band by band (``stream.judge_render``), print, write the report
    folder; returns the exit code (0 pass, 1 fail)."""
    from . import compare as cmp
    from .stream import judge_render

    tol = args.tol if args.tol is not None else cmp.default_tolerance(scene.render.engine)
    # verify is the study's own check, so its folder always shows the pictures; compare
    # (a test-suite tool) keeps them only on failure, like Blender's render tests
    images = True if args.command == "verify" else None
    with _progress(args, "evaluating") as bar:
        metrics, evaluation, writer = judge_render(render_path, scene, tol, report_dir,
                                                   progress=bar,
                                                   reference_exr=args.reference_exr)
    from .accel import status  # which path evaluated: the report says (docs/performance.md)

    doc = cmp.report(metrics, render_path=render_path, scene_path=scene_path,
                     evaluation=evaluation, engine=scene.render.engine,
                     extra={**(extra or {}), "evaluator": status()})
    if render.srgb_decoded:
        doc["note"] = "the render was an 8-bit display image, decoded from sRGB to linear"
    if writer is not None:
        written = writer.finish(doc, images)
        doc["files"] = [str(p) for p in written]
        doc["report_path"] = str(Path(report_dir) / "report.json")
    if args.json:
        # One line: the add-on's verify reads the last JSON line of stdout (addon/verify.py).
        print(json.dumps(doc, allow_nan=False))
    else:
        print(metrics.summary())
        for line in metrics.aov_lines():
            print(f"  {line}")
        if report_dir is not None:
            print(f"report: {Path(report_dir) / 'report.json'}")
    return 0 if metrics.passed() else 1


# ---------------------------------------------------------------------------------------------
# verbs


#: Every file ``compare.write_report`` may write into a report folder.
REPORT_FILES = ("report.json", "diff.png", "render.png", "reference.png", "reference.exr")

#: verify's report folder inside a study folder (a new render there removes its files:
#: ``phong_study.render.Staging``).
REPORT_FOLDER = "verify"

#: Image formats ``evaluate -o`` writes, by suffix.
OUTPUT_SUFFIXES = (".exr", ".png")


def _outputs_apart(option, outputs, inputs):
    """Refuse (CLIError) when an output path would be one of the input files: a command never
    writes over what it reads."""
    given = {os.path.realpath(p): Path(p) for p in inputs}
    for out in outputs:
        if os.path.realpath(out) in given:
            raise CLIError(f"{option}: {PROG} would write {Path(out).name} over the input "
                           f"{given[os.path.realpath(out)]}: choose another place")


def cmd_evaluate(args):
    from .stream import write_evaluation

    out = Path(args.output)
    if not args.output or out.name in ("", ".", ".."):
        raise CLIError("-o: expected an image file name ending in .exr or .png")
    if out.is_dir():
        raise CLIError(f"-o {out}: is a folder, expected an image file name (.exr or .png)")
    if out.suffix.lower() not in OUTPUT_SUFFIXES:
        raise CLIError(f"-o {out}: expected a name ending in .exr (linear float, with AOVs) or "
                       f".png (8-bit sRGB preview), got {out.suffix or 'no suffix'!r}")
    scene = _load_scene(args.scene)
    _outputs_apart("-o", [out], scene.files)
    if out.suffix.lower() == ".exr":  # the evaluator's float64 values, stored as float32
        if (msg := limits.image_refusal(scene, "exr")) is not None:
            raise CLIError(f"-o {out}: {msg}; or write a .png preview")
    out_folder(out.parent if str(out.parent) else ".")
    start = time.perf_counter()
    with _progress(args, "evaluating") as bar:
        covered = write_evaluation(scene, [out], bar)
    w, h = scene.camera.size
    print(f"wrote {out} ({w}x{h}, {covered} object pixels, "
          f"{time.perf_counter() - start:.2f} s)")
    return 0


def cmd_compare(args):
    from . import imageio

    with imageio.RenderFile(args.render) as render:  # its headers: read band by band later
        pass
    scene = _load_scene(args.scene)
    _check_size(render, scene, args.render, args.scene)
    if args.report:
        _outputs_apart("--report", [Path(args.report) / f for f in REPORT_FILES],
                       [args.render, *scene.files])
    report_dir = out_folder(args.report, "report folder") if args.report else None
    return _compare_and_report(args, render, scene, args.render, args.scene, report_dir)


def cmd_verify(args):
    from . import imageio

    out_dir = Path(args.out_dir)
    if not out_dir.is_dir():
        raise CLIError(f"{out_dir}: no such study folder (make one with `{PROG} render`)")
    scene_path, render_path = out_dir / "scene.json", out_dir / "render.exr"
    scene = _load_scene(scene_path)
    with imageio.RenderFile(render_path) as render:  # its headers: read band by band later
        pass
    _check_size(render, scene, render_path, scene_path)
    report = Path(args.report or out_dir / REPORT_FOLDER)
    _outputs_apart("--report", [report / f for f in REPORT_FILES],
                   [render_path, out_dir / "render.json", *scene.files])
    report_dir = out_folder(report, "report folder")
    return _compare_and_report(args, render, scene, render_path, scene_path, report_dir,
                               extra={"render_info": _render_info(out_dir / "render.json")})


def _render_info(path):
    """render.json from the headless render (timings, settings), or None if absent, unreadable
    or not a JSON object the report can hold again (a deeply nested file would fail when the
    report is written): it only enriches the report."""
    try:
        if os.path.getsize(path) > 16 * 2**20:  # its real size is a few kB
            return None
        with open(path, encoding="utf-8") as f:
            info = json.load(f)
        json.dumps(info, allow_nan=False)
    except (OSError, ValueError, RecursionError):
        return None
    return info if isinstance(info, dict) else None


def cmd_render(args):
    from .blender_runner import BlenderFailed, finished, run_module

    check_render_request(args.blend, args.demo, args.backend, args.engine, args.resolution,
                         args.samples)
    _check_blender(args)
    out = out_folder(args.output, create=False)  # the child makes it, once nothing is refused
    _check_headless()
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
    log = _blender_log(args)
    try:
        with _private_temp_folder():
            try:
                proc = run_module("phong_study.headless", child, blender=args.blender, log=log)
            except children.Stopped as stop:
                after = (f"after the new study was complete in {out}"
                         if "committed" in stop.reported else
                         f"the Blender render was ended too, and {out} is as it was")
                raise children.Stopped(stop.signum, after) from None
        try:
            code = finished(proc, log)
            if code == 0 and "committed" not in proc.reported:
                raise BlenderFailed(f"{proc.args[0]} ended with exit status 0 but wrote no "
                                    f"study into {out}")
        except BlenderFailed:
            failed = True
            raise
    finally:
        if code != 0:
            _remove_partial_render(out, existed)
        _keep_log(code, log, out, failed)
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


def _remove_partial_render(out, existed):
    """After a refused, failed or interrupted render: the partial folders a child left in
    ``out`` (its files move out of them only when all are written), and ``out`` itself when it
    did not exist before and is left empty."""
    if not out.is_dir():
        return
    for partial in out.glob(".phong_study-partial-*"):
        shutil.rmtree(partial, ignore_errors=True)
    if not existed and not any(out.iterdir()):
        out.rmdir()


def _check_headless():
    """The add-on's headless entry must be installed (pip) or beside this package (a checkout).
    Checked by file, not by import: importing the add-on package here would import bpy into
    this (OpenImageIO) process."""
    from .blender_runner import BlenderNotFound, addon_init

    try:
        init = addon_init()
    except BlenderNotFound:
        init = None
    if init is None or not (init.parent / "headless.py").is_file():
        raise CLIError("the add-on's headless entry (phong_study.headless) is not installed: "
                       "`pip install -e .` from the repository installs it")


def cmd_demo(args):
    """A classroom demo script when one is called NAME, else a built-in evaluator scene."""
    scripts = demo_scripts()
    if args.name in scripts:
        return run_demo_script(scripts[args.name], Path(args.output), args.resolution, args)
    from . import demo

    if args.name in demo.NAMES:
        return run_demo(args.name, Path(args.output), args)
    raise CLIError(f"unknown demo {args.name!r}: classroom demos (Blender) are "
                   f"{', '.join(scripts) or 'not found (see $PHONG_STUDY_DEMOS)'}; evaluator "
                   f"scenes are {', '.join(demo.NAMES)}")


def demo_scripts():
    """The classroom demos, {name: path of demo_scenes/NAME.py}. The folder is
    ``$PHONG_STUDY_DEMOS`` or the checkout's ``demo_scenes/`` beside this package (an editable
    install); files starting with ``_`` are helpers, not demos."""
    folder = os.environ.get("PHONG_STUDY_DEMOS")
    folder = Path(folder) if folder else Path(__file__).resolve().parent.parent / "demo_scenes"
    if not folder.is_dir():
        return {}
    return {p.stem: p for p in sorted(folder.glob("*.py")) if not p.name.startswith("_")}


def run_demo_script(script, out_dir, resolution, args):
    """Run ``script`` in Blender (a bpy child process, or the --blender program), as ``blender
    --python script -- --out DIR`` would; its output streams through. Returns its exit code
    (0 all verified, 1 a verification failed, 2 bad input)."""
    from .blender_runner import BlenderFailed, finished, run_script

    _check_blender(args)
    out_dir = out_folder(out_dir)
    child = ["--", "--out", str(out_dir.resolve())]
    if resolution is not None:
        child += ["--resolution", str(resolution[0]), str(resolution[1])]
    child += ["--slides"] * args.slides + ["--no-labels"] * args.no_labels
    log = _blender_log(args)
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
        _keep_log(code, log, out_dir, failed)
    return code


def run_demo(name, out_dir, args):
    """Evaluate the built-in evaluator scene ``name`` (no Blender); write ``out_dir/NAME.png``
    (sRGB preview) and ``out_dir/NAME.exr`` (linear, with AOVs)."""
    from . import demo
    from .stream import write_evaluation

    if name not in demo.NAMES:
        raise CLIError(f"unknown demo {name!r}: choose one of {', '.join(demo.NAMES)}")
    out_dir = out_folder(out_dir)
    kwargs = {} if args.resolution is None else {"resolution": tuple(args.resolution)}
    scene = demo.build(name, **kwargs)
    start = time.perf_counter()
    png, exr = out_dir / f"{name}.png", out_dir / f"{name}.exr"
    with _progress(args, f"demo {name}") as bar:
        write_evaluation(scene, [png, exr], bar)
    w, h = scene.camera.size
    print(f"wrote {png} and {exr} ({w}x{h}, {time.perf_counter() - start:.2f} s)")
    return 0


def cmd_bench(args):
    """Run the bench (``python -m phong_bench``) with the arguments given after ``bench``.

    The bench is an application on top of this core, shipped with the repository but not with
    the extension, so it runs by module name in a child process, as ``render`` runs the
    add-on's headless entry: the core never imports it.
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


if __name__ == "__main__":
    sys.exit(main())
