"""``blender-phong``: evaluate scenes, compare renders, render and verify studies headless.

Exit codes: 0 success / within tolerance, 1 outside tolerance (compare, verify), 2 bad input.
Every bad input (missing or malformed file, newer schema, size mismatch, unwritable folder, no
Blender, a scene too large for memory) is one line on stderr, ``blender-phong: error: <what>``,
never a traceback. Only the project's own error types, OSError and MemoryError are turned into
that line: anything else is a bug and keeps its traceback.

OpenImageIO and the evaluator are imported inside the verbs, so ``blender-phong --help`` and
``render`` (which only starts a Blender child process) stay light.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

from . import __version__, variants
from .arguments import CLIError, Parser, nonnegative_float, one_line, out_folder, positive_int

PROG = "blender-phong"


def _handled_errors():
    """The error types that mean bad input: the project's own, OSError and MemoryError."""
    from .blender_runner import BlenderNotFound
    from .scene import SceneError

    types = [CLIError, SceneError, BlenderNotFound, OSError, MemoryError]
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
        elif extra:
            parser.error(f"unrecognized arguments: {' '.join(extra)}")
        if args.command is None:
            raise CLIError(f"choose a command: evaluate, compare, render, verify, demo or bench "
                           f"(see `{PROG} --help`)")
        return int(args.func(args) or 0)
    except SystemExit as exc:  # --help and --version
        return exc.code if isinstance(exc.code, int) else 0
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        if not isinstance(exc, _handled_errors()):
            raise
        print(f"{PROG}: error: {one_line(exc)}", file=sys.stderr)
        return 2


# ---------------------------------------------------------------------------------------------
# the parser


def build_parser():
    p = Parser(prog=PROG, description="Phong Study: evaluate the lecture's Phong model and "
                "check Blender renders against it. Exit 0 ok, 1 outside tolerance, 2 bad input.")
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
                     "the render fails also render.png, reference.png, reference.exr")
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
    d.set_defaults(func=cmd_demo)

    b = sub.add_parser("bench", help="the accuracy-versus-time study: error against the exact "
                       "sphere and render time of flat, Gouraud and Phong over tessellation, "
                       "backends and engines (`blender-phong bench --help`)", add_help=False)
    b.add_argument("bench_args", nargs=argparse.REMAINDER)
    b.set_defaults(func=cmd_bench)
    return p


def _compare_options(parser, report_help):
    parser.add_argument("--tol", type=nonnegative_float, metavar="T",
                        help="max abs error per pixel (default from the scene's render.engine: "
                        "cycles 1e-4, eevee 2e-3)")
    parser.add_argument("--report", metavar="DIR", help=report_help)
    parser.add_argument("--json", action="store_true", help="print the report as JSON")


# ---------------------------------------------------------------------------------------------
# helpers


def _progress(args, label):
    from .progress import Progress

    return Progress(label, enabled=args.progress)


def _evaluate(scene, args, label="evaluating"):
    from .evaluate import evaluate

    with _progress(args, label) as bar:
        return evaluate(scene, progress=bar)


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


def _compare_and_report(args, render, scene, evaluation, render_path, scene_path, report_dir,
                        extra=None):
    """Compare, print, write the report folder; returns the exit code (0 pass, 1 fail)."""
    from . import compare as cmp

    tol = args.tol if args.tol is not None else cmp.default_tolerance(scene.render.engine)
    metrics = cmp.compare(render.rgb, evaluation, tol, aovs=render.aovs)
    doc = cmp.report(metrics, render_path=render_path, scene_path=scene_path,
                     evaluation=evaluation, engine=scene.render.engine, extra=extra)
    if render.srgb_decoded:
        doc["note"] = "the render was an 8-bit display image, decoded from sRGB to linear"
    if report_dir is not None:
        # verify is the study's own check, so its folder always shows the pictures; compare
        # (a test-suite tool) writes them only on failure, like Blender's render tests
        images = True if args.command == "verify" else None
        written = cmp.write_report(report_dir, render.rgb, evaluation, metrics, doc,
                                   images=images)
        doc["files"] = [str(p) for p in written]
        doc["report_path"] = str(Path(report_dir) / "report.json")
    if args.json:
        # One line: the add-on's verify reads the last JSON line of stdout (addon/verify.py).
        print(json.dumps(doc, allow_nan=False))
    else:
        print(metrics.summary())
        for name, m in metrics.aovs.items():
            print(f"  AOV {name}: {m.summary()}")
        if report_dir is not None:
            print(f"report: {Path(report_dir) / 'report.json'}")
    return 0 if metrics.passed() else 1


# ---------------------------------------------------------------------------------------------
# verbs


def cmd_evaluate(args):
    from . import compare, imageio

    scene = _load_scene(args.scene)
    out = Path(args.output)
    out_folder(out.parent if str(out.parent) else ".")
    start = time.perf_counter()
    ev = _evaluate(scene, args)
    if out.suffix.lower() == ".png":
        imageio.write_png(out, ev.image)
    else:
        imageio.write_exr(out, ev.image, compare.evaluation_aovs(ev))
    h, w = ev.image.shape[:2]
    print(f"wrote {out} ({w}x{h}, {int(ev.coverage.sum())} object pixels, "
          f"{time.perf_counter() - start:.2f} s)")
    return 0


def cmd_compare(args):
    from . import imageio

    render = imageio.read_render(args.render)
    scene = _load_scene(args.scene)
    _check_size(render, scene, args.render, args.scene)
    report_dir = out_folder(args.report, "report folder") if args.report else None
    ev = _evaluate(scene, args)
    return _compare_and_report(args, render, scene, ev, args.render, args.scene, report_dir)


def cmd_verify(args):
    from . import imageio

    out_dir = Path(args.out_dir)
    if not out_dir.is_dir():
        raise CLIError(f"{out_dir}: no such study folder (make one with `{PROG} render`)")
    scene_path, render_path = out_dir / "scene.json", out_dir / "render.exr"
    scene = _load_scene(scene_path)
    render = imageio.read_render(render_path)
    _check_size(render, scene, render_path, scene_path)
    report_dir = out_folder(args.report or out_dir / "verify", "report folder")
    ev = _evaluate(scene, args)
    return _compare_and_report(args, render, scene, ev, render_path, scene_path, report_dir,
                               extra={"render_info": _render_info(out_dir / "render.json")})


def _render_info(path):
    """render.json from the headless render (timings, settings), or None if absent/unreadable:
    it only enriches the report."""
    try:
        with open(path, encoding="utf-8") as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def cmd_render(args):
    from .blender_runner import bpy_python, run_module

    if args.blend is None and args.demo is None:
        raise CLIError("give a SCENE.blend to render or --demo NAME for a built-in scene")
    if args.blend is not None and args.demo is not None:
        raise CLIError("give either SCENE.blend or --demo NAME, not both")
    if args.blend is not None:
        blend = Path(args.blend)
        if not blend.is_file():
            raise CLIError(f"{blend}: no such .blend file")
        if blend.suffix.lower() != ".blend":
            raise CLIError(f"{blend}: expected a .blend file")
    if not variants.renders_in(args.backend, args.engine):
        raise CLIError("the osl backend runs in Cycles only: use --engine cycles or "
                       "--backend nodes")
    python = bpy_python()  # BlenderNotFound says how to install bpy
    if shutil.which(python) is None:
        raise CLIError(f"{python}: the Python to run Blender in does not exist or cannot run "
                       f"(check $PHONG_STUDY_BPY_PYTHON)")
    out_folder(args.output)
    _check_headless()
    child = [] if args.blend is None else [str(Path(args.blend).resolve())]
    child += ["--mode", args.mode, "--backend", args.backend, "--engine", args.engine,
              "-o", str(Path(args.output).resolve())]
    if args.demo is not None:
        child += ["--demo", args.demo]
    if args.resolution is not None:
        child += ["--resolution", str(args.resolution[0]), str(args.resolution[1])]
    if args.samples is not None:
        child += ["--samples", str(args.samples)]
    return run_module("phong_study.headless", child).returncode


def _check_headless():
    """The add-on's headless entry must be installed. Checked by file, not by import: importing
    the add-on package here would import bpy into this (OpenImageIO) process."""
    spec = importlib.util.find_spec("phong_study")
    folders = list(spec.submodule_search_locations or []) if spec is not None else []
    if not any((Path(f) / "headless.py").is_file() for f in folders):
        raise CLIError("the add-on's headless entry (phong_study.headless) is not installed: "
                       "`pip install -e .` from the repository installs it")


def cmd_demo(args):
    """A classroom demo script when one is called NAME, else a built-in evaluator scene."""
    scripts = demo_scripts()
    if args.name in scripts:
        return run_demo_script(scripts[args.name], Path(args.output), args.resolution)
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


def run_demo_script(script, out_dir, resolution):
    """Run ``script`` in a bpy child process, as ``blender --python script -- --out DIR``
    would; its output streams through. Returns its exit code (0 all verified, 1 a verification
    failed, 2 bad input)."""
    from .blender_runner import bpy_python, run_script

    python = bpy_python()  # BlenderNotFound says how to install bpy
    if shutil.which(python) is None:
        raise CLIError(f"{python}: the Python to run Blender in does not exist or cannot run "
                       f"(check $PHONG_STUDY_BPY_PYTHON)")
    out_dir = out_folder(out_dir)
    child = ["--", "--out", str(out_dir.resolve())]
    if resolution is not None:
        child += ["--resolution", str(resolution[0]), str(resolution[1])]
    return run_script(script, child).returncode


def run_demo(name, out_dir, args):
    """Evaluate the built-in evaluator scene ``name`` (no Blender); write ``out_dir/NAME.png``
    (sRGB preview) and ``out_dir/NAME.exr`` (linear, with AOVs)."""
    from . import compare, demo, imageio

    if name not in demo.NAMES:
        raise CLIError(f"unknown demo {name!r}: choose one of {', '.join(demo.NAMES)}")
    out_dir = out_folder(out_dir)
    kwargs = {} if args.resolution is None else {"resolution": tuple(args.resolution)}
    scene = demo.build(name, **kwargs)
    start = time.perf_counter()
    ev = _evaluate(scene, args, f"demo {name}")
    png, exr = out_dir / f"{name}.png", out_dir / f"{name}.exr"
    imageio.write_png(png, ev.image)
    imageio.write_exr(exr, ev.image, compare.evaluation_aovs(ev))
    h, w = ev.image.shape[:2]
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
    return subprocess.run([sys.executable, "-m", "phong_bench", *argv]).returncode


if __name__ == "__main__":
    sys.exit(main())
