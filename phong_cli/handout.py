"""``blender-phong handout``: the core's verb (a study folder or a demo name), and a .blend's
study exported by the add-on in a Blender child process (``phong_study.handout_child``)."""

from __future__ import annotations

import tempfile
from pathlib import Path

from blender_phong import grade_cli
from blender_phong.arguments import CLIError


def add_handout(sub):
    h = grade_cli.add_handout(sub, source_help="a study folder (scene.json + scene.npz), a "
                              ".blend with the study applied, or a built-in demo name "
                              "(ellipsoid, modes, ortho)", more_options=_blender_option)
    h.set_defaults(func=cmd_handout)


def _blender_option(parser):
    parser.add_argument("--blender", metavar="PATH",
                        help="a .blend SOURCE: the Blender program to export it with (default: "
                        "$PHONG_STUDY_BLENDER, else the bpy wheel of this Python)")


def cmd_handout(args):
    path = Path(args.source)
    if path.suffix.lower() != ".blend" or path.is_dir():
        return grade_cli.cmd_handout(args)
    if args.resolution is not None:
        raise CLIError("--resolution: a .blend keeps its own resolution")
    return grade_cli.handout_scene(args, blend_scene(path, args.blender))


def blend_scene(path, blender):
    """The study scene of a .blend, exported by the add-on in a Blender child process: the
    study must be applied there."""
    from blender_phong.scene import Scene

    from . import blender_runner as runner
    from .render import check_addon_entry

    if not path.is_file():
        raise CLIError(f"{path}: no such .blend file")
    if runner.blender_program(blender) is None:
        runner.bpy_python()  # BlenderNotFound says how to install bpy
    check_addon_entry("handout_child.py", "the add-on (phong_study)")
    with tempfile.TemporaryDirectory(prefix="phong-study-handout-") as tmp:
        json_path = Path(tmp) / "scene.json"
        proc = runner.run_module("phong_study.handout_child",
                                 [str(path.resolve()), str(json_path)], capture=True,
                                 blender=blender)
        if proc.returncode != 0 or not json_path.is_file():
            lines = [s for s in proc.stderr.splitlines() if s.strip()]
            line = lines[-1] if lines else f"Blender exited with status {proc.returncode}"
            raise CLIError(f"{path}: {line.removeprefix('blender-phong: error: ')}")
        return Scene.load(json_path)
