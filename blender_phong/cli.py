"""The core's command line: evaluate scenes, compare renders, verify study folders, and the
verbs of :mod:`grade_cli`; the error handling every verb shares (:func:`main`).

Everything here runs without Blender. The ``blender-phong`` console command is this command
line with the verbs that drive Blender added by the layer above the core (they are handed in as
``verbs``: this module does not know them); ``python -m blender_phong.cli`` is the core's own,
which Verify and Export Handout run inside Blender (docs/architecture.md).

Exit codes: 0 success / within tolerance, 1 outside tolerance (compare, verify: a verdict, and
only a verdict), 2 anything else. Every bad input (docs/bad-input.md: a missing or malformed
file, a value past its bound, an output over an input, no Blender, ...) is one line on stderr,
``blender-phong: error: <what>``, never a traceback, and every check runs before anything is
written or rendered; so are a signal (SIGINT, SIGTERM, SIGHUP: ``children``), a closed stdout,
a child process that does not finish. Anything else is a bug: one line saying so, exit
2, and its traceback in a file the line names.

OpenImageIO is imported inside the verbs that read or write images, so ``--help`` (and a verb
that only starts a child process) never loads it.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import tempfile
import time
import traceback
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from . import __version__, children, limits, page_advice
from .arguments import (
    CLIError,
    Parser,
    one_line,
    out_folder,
    positive_int,
    remove_made,
    tolerance,
)

PROG = "blender-phong"


def _handled_errors(extra=()):
    """The error types that mean bad input: the project's own (and ``extra``, the caller's),
    OSError and MemoryError."""
    from .scene import SceneError

    types = [CLIError, SceneError, *extra, OSError, MemoryError]
    for module, names in (("blender_phong.imageio", ("ImageError",)),
                          ("blender_phong.compare", ("CompareError",)),
                          ("blender_phong.evaluate", ("ResolutionTooLarge",))):
        mod = sys.modules.get(module)  # only modules a verb imported can have raised
        types += [getattr(mod, n) for n in names if isinstance(getattr(mod, n, None), type)]
    return tuple(types)


def main(argv: Sequence[str] | None = None, verbs: Sequence[Callable] | None = None,
         handled: tuple[type[BaseException], ...] = ()) -> int:
    """Run the CLI; returns the exit code (the console script passes it to sys.exit).

    verbs : the functions that add the subcommands, in the order of ``--help`` (default
    :data:`VERBS`, the core's own); handled : exception types the added verbs raise for bad
    input (one line, exit 2, like the core's own).
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    page_advice.turn_off()  # one evaluation per process: 4 KB pages (page_advice says why)
    try:
        parser = build_parser(verbs)
        # a verb that parses its own options (``passthrough``: the name of its REMAINDER
        # argument) gets them all: argparse's REMAINDER misses leading "--flags"
        args, extra = parser.parse_known_args(argv)
        if getattr(args, "passthrough", None):
            setattr(args, args.passthrough, extra + list(getattr(args, args.passthrough)))
        elif getattr(args, "command", None) == "explain" and extra \
                and not any(x.startswith("-") for x in extra):
            args.paths += extra  # IMAGE after --pixel X Y (argparse does not intermix)
        elif extra:
            parser.error(f"unrecognized arguments: {' '.join(extra)}")
        if args.command is None:
            *names, last = parser.commands
            raise CLIError(f"choose a command: {', '.join(names)} or {last} "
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
        if not isinstance(exc, _handled_errors(handled)):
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


def build_parser(verbs: Sequence[Callable] | None = None) -> Parser:
    """The parser with the subcommands ``verbs`` add (default :data:`VERBS`); its
    ``commands`` are their names, in order."""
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
    for add in VERBS if verbs is None else verbs:
        add(sub)
    p.commands = list(sub.choices)
    return p


def add_evaluate(sub):
    e = sub.add_parser("evaluate", help="evaluate a scene: write the reference image (with "
                       "ambient/diffuse/specular AOV channels)")
    e.add_argument("scene", metavar="SCENE.json")
    e.add_argument("-o", "--output", required=True, metavar="REF.exr",
                   help="output image: .exr (float, with AOVs) or .png (8-bit sRGB preview)")
    e.set_defaults(func=cmd_evaluate)


def add_compare(sub):
    c = sub.add_parser("compare", help="compare a render with the evaluator (exit 0 within "
                       "tolerance, 1 outside, 2 bad input)")
    c.add_argument("render", metavar="RENDER.exr")
    c.add_argument("scene", metavar="SCENE.json")
    _compare_options(c, report_help="write report.json and the heat-map diff.png here; when "
                     "the render fails also render.png and reference.png")
    c.set_defaults(func=cmd_compare)


def add_verify(sub):
    v = sub.add_parser("verify", help="compare OUT_DIR/render.exr with the evaluation of "
                       "OUT_DIR/scene.json; report in OUT_DIR/verify/")
    v.add_argument("out_dir", metavar="OUT_DIR")
    _compare_options(v, report_help="report folder (default OUT_DIR/verify)")
    v.set_defaults(func=cmd_verify)


def add_demo(sub, help="evaluate a built-in evaluator scene (ellipsoid, modes, ortho) "
             "without Blender"):
    """The ``demo`` verb (returned, so a layer above can add options and its own ``func``)."""
    d = sub.add_parser("demo", help=help)
    d.add_argument("name", metavar="NAME")
    d.add_argument("-o", "--output", required=True, metavar="DIR")
    d.add_argument("--resolution", nargs=2, type=positive_int, metavar=("W", "H"))
    d.set_defaults(func=cmd_demo)
    return d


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
    # which backend evaluated, and why: the report says (docs/performance.md)
    doc = cmp.report(metrics, render_path=render_path, scene_path=scene_path,
                     evaluation=evaluation, engine=scene.render.engine,
                     extra={**(extra or {}), "evaluator": evaluation.evaluator})
    if render.srgb_decoded:
        doc["note"] = "the render was an 8-bit display image, decoded from sRGB to linear"
    if writer is not None:
        written = writer.finish(doc, images)
        doc["files"] = [str(p) for p in written]
        doc["report_path"] = str(Path(report_dir) / "report.json")
    if args.json:
        # One line: the add-on's Verify reads the last JSON line of stdout (docs/gui.md).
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

#: verify's report folder inside a study folder (a new study render there removes its files).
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


def cmd_demo(args):
    """A built-in evaluator scene."""
    from . import demo

    if args.name not in demo.NAMES:
        raise CLIError(f"unknown demo {args.name!r}: the evaluator's scenes are "
                       f"{', '.join(demo.NAMES)}")
    return run_demo(args.name, Path(args.output), args)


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


def _grade_verbs(sub):
    from . import grade_cli

    grade_cli.add_parsers(sub)  # handout, grade, explain


#: The core's subcommands, in the order of ``--help``.
VERBS = (add_evaluate, add_compare, add_verify, add_demo, _grade_verbs)


if __name__ == "__main__":
    sys.exit(main())
