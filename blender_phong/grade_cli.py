"""The grading verbs of ``blender-phong``: ``handout``, ``grade`` and ``explain``.

Registered by ``cli.build_parser`` (:func:`add_parsers`; a layer above the core may register
``handout`` itself, with more sources, through :func:`add_handout` and :func:`handout_scene`,
and the other two with :func:`add_grade` and :func:`add_explain`); errors are the CLI's one
line and exit 2 (HandoutError is a SceneError; unreadable images raise ImageError), a grade's
FAIL exits 1.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from .arguments import CLIError, out_folder, positive_int
from .progress import Progress


def add_parsers(sub):
    """Add the three verbs to the CLI's subparsers."""
    add_handout(sub)
    add_grade(sub)
    add_explain(sub)


def add_handout(sub, source_help="a study folder (scene.json + scene.npz) or a built-in demo "
                "name (ellipsoid, modes, ortho)", more_options=None):
    """The ``handout`` verb (returned, so a layer above can set its own ``func``);
    ``more_options(parser)`` adds a layer's options after ``--resolution``."""
    h = sub.add_parser("handout", help="write a scene handout for students' own renderers: "
                       "DIR/scene.json, DIR/meshes/*.obj, DIR/README.md; the references in "
                       "DIR-instructor/ (docs/handout-format.md)")
    h.add_argument("source", metavar="SOURCE", help=source_help)
    h.add_argument("-o", "--output", required=True, metavar="DIR")
    h.add_argument("--resolution", nargs=2, type=positive_int, metavar=("W", "H"),
                   help="image size (demo scenes; a study folder keeps its own)")
    if more_options is not None:
        more_options(h)
    h.add_argument("--no-reference", action="store_true",
                   help="do not write DIR-instructor/ (the reference images)")
    h.set_defaults(func=cmd_handout)
    return h


def add_grade(sub):
    g = sub.add_parser("grade", help="grade a student's image of a handout (exit 0 PASS, "
                       "1 FAIL with a diagnosis, 2 bad input; docs/grading.md)")
    g.add_argument("handout", metavar="HANDOUT", help="the handout folder (or its scene.json)")
    g.add_argument("image", metavar="IMAGE|SUBMISSIONS/",
                   help="EXR, PFM (bottom row first), PNG 8/16-bit or PPM/PNM; or a folder "
                   "of students' submissions, graded into the class report -o REPORT/")
    g.add_argument("-o", "--output", metavar="REPORT/", help="the class report's folder: "
                   "index.html, grades.csv, grades.json (class_report.py)")
    g.add_argument("--no-flip", dest="flip", action="store_false",
                   help="the class report without the perceptual FLIP figure")
    g.add_argument("--encoding", choices=("srgb", "linear"),
                   help="what an 8/16-bit image holds (default srgb)")
    g.add_argument("--no-diagnosis", action="store_true", help="the verdict only")
    g.add_argument("--json", action="store_true", help="print the grade as one JSON line")
    g.set_defaults(func=cmd_grade)


def add_explain(sub):
    e = sub.add_parser("explain", help="trace one pixel of a handout through the formula "
                       "(and against an image)")
    # one list: argparse cannot put an optional positional after an option (--pixel X Y IMAGE)
    e.add_argument("paths", nargs="+", metavar="HANDOUT [IMAGE]",
                   help="the handout folder, and optionally the image to compare")
    e.add_argument("--pixel", nargs=2, type=int, required=True, metavar=("X", "Y"),
                   help="X the column from the left, Y the row from the top")
    e.add_argument("--encoding", choices=("srgb", "linear"))
    e.add_argument("--json", action="store_true", help="print the trace as JSON")
    e.set_defaults(func=cmd_explain)


def _source_scene(source, resolution):
    from . import demo
    from .scene import Scene

    path = Path(source)
    if path.is_dir():
        if resolution is not None:
            raise CLIError("--resolution: a study folder keeps its own resolution")
        return Scene.load(path / "scene.json")
    if path.suffix.lower() == ".json" and path.is_file():
        return Scene.load(path)
    if path.suffix.lower() == ".blend":
        raise CLIError(f"{source}: a .blend needs Blender to export its study, which this "
                       f"command line does not start: `blender-phong handout` (`pip install -e "
                       f".` from the repository) does")
    if source in demo.NAMES:
        return demo.build(source, **({} if resolution is None else
                                     {"resolution": tuple(resolution)}))
    raise CLIError(f"{source}: neither a study folder (scene.json + scene.npz) nor a demo "
                   f"({', '.join(demo.NAMES)})")


def cmd_handout(args):
    return handout_scene(args, _source_scene(args.source, args.resolution))


def handout_scene(args, scene):
    """Write the handout of ``scene`` into ``args.output`` (the handout verb's options)."""
    from .evaluate import check_memory
    from .handout import instructor_folder, write_handout

    check_memory(scene)
    out = Path(args.output)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise CLIError(f"{out}: exists and is not an empty folder: choose a new one")
    inst = instructor_folder(out)
    if not args.no_reference and inst.exists() and any(inst.iterdir()):
        raise CLIError(f"{inst}: the instructor's folder exists already: choose another -o")
    out_folder(out, "handout folder")
    made_inst = not inst.exists()
    try:
        with Progress("evaluating the references", enabled=args.progress) as bar:
            path = write_handout(scene, out, reference=not args.no_reference, progress=bar)
    except BaseException:
        # nothing is left over: the folders were new or empty, so they go back to that
        for folder, remove in ((out, False), (inst, made_inst)):
            if folder.is_dir():
                for child in folder.iterdir():
                    shutil.rmtree(child) if child.is_dir() else child.unlink()
                if remove:
                    folder.rmdir()
        raise
    print(f"wrote {path.parent}/ (scene.json, README.md, meshes/) for students")
    if not args.no_reference:
        print(f"wrote {inst}/ (reference.exr, .pfm, .png, reference-linear.png): instructor "
              f"only")
    return 0


def cmd_grade(args):
    if Path(args.image).is_dir():  # a class: the class report
        from . import class_report

        return class_report.run(args)
    if args.output is not None:
        raise CLIError(f"-o: {args.image} is one image (its grade is printed); -o names the "
                       f"report of a folder of submissions")
    from .diagnosis import diagnose
    from .grading import grade_submission
    from .handout import load_handout
    from .submission import check_size, evaluation_of, read_submission

    handout = load_handout(Path(args.handout))
    sub = read_submission(Path(args.image), args.encoding)
    check_size(handout, sub)
    with Progress("evaluating the handout", enabled=args.progress) as bar:
        evaluation_of(handout, progress=bar)
    grade = grade_submission(handout, sub, diagnose=False)
    if not grade.passed and not args.no_diagnosis:
        with Progress("diagnosing", enabled=args.progress) as bar:
            grade.diagnosis = diagnose(handout, sub, progress=bar)
    if args.json:
        print(json.dumps(grade.to_dict(), allow_nan=False))
    else:
        print(grade.summary)
        print(f"  judged in {grade.space} to {grade.tolerance:.3g}; "
              f"{grade.within_share:.2%} of {grade.object_pixels} object pixels within")
        if grade.diagnosis is not None:
            d = grade.diagnosis
            print(f"  diagnosis: {d.name}: {d.line}")
            if d.also:
                print(f"  (matches as well: {', '.join(d.also)})")
    return 0 if grade.passed else 1


def cmd_explain(args):
    from .explain import explain_pixel, format_trace
    from .handout import load_handout

    if len(args.paths) > 2:
        raise CLIError(f"explain: expected HANDOUT [IMAGE], got {len(args.paths)} paths")
    args.handout, args.image = args.paths[0], (args.paths[1:] or [None])[0]
    handout = load_handout(Path(args.handout))
    x, y = args.pixel
    try:
        trace = explain_pixel(handout, x, y, None if args.image is None else Path(args.image),
                              encoding=args.encoding)
    except ValueError as exc:
        if type(exc) is not ValueError:
            raise
        raise CLIError(str(exc)) from None
    if args.json:
        print(json.dumps(trace, allow_nan=False))
    else:
        print("\n".join(format_trace(trace)))
    return 0
