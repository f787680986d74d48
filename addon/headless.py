"""Headless study render: ``python -m phong_study.headless [SCENE.blend] --mode {flat,gouraud,
phong} --backend {nodes,osl} --engine {cycles,eevee} -o OUT_DIR [--demo NAME] [--resolution W H]
[--samples N]``.

Opens the .blend (or builds a built-in demo scene), applies the study material to every visible
mesh object, renders ``OUT_DIR/render.exr`` and writes the evaluator's ``scene.json`` +
``scene.npz`` and ``render.json`` beside it. The .blend itself is never saved.

Bad input gives one line on stderr, ``blender-phong: error: <what>`` (this runs as the child of
``blender-phong render``, so it speaks with the CLI's name), and exit status 2, never a
traceback. Every check (``preflight``) runs before the study is applied and before OUT_DIR is
made, and the .blend is only read. The files are written into a partial folder inside OUT_DIR
and moved into place once all are there, so a refused, failed or interrupted run leaves no file
behind (and an earlier study in OUT_DIR is kept until the new one is complete).
"""

import argparse
import os
import shutil
import signal
import sys

import bpy

from blender_phong import variants
from blender_phong.arguments import CLIError, check_render_request

from . import livelinks

DEMOS = variants.RENDER_DEMOS

#: The prefix of the one error line: the user typed ``blender-phong render``.
PROG = "blender-phong"


class UsageError(Exception):
    """Bad command line or input file; the message says what to change."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise UsageError(message)


def parse_args(argv):
    p = _Parser(prog="phong_study.headless", description=__doc__.split("\n\n")[0])
    p.add_argument("blend", nargs="?", help="the .blend to render (omit with --demo)")
    p.add_argument("--mode", choices=variants.MODE_NAMES, default="phong")
    p.add_argument("--backend", choices=variants.BACKEND_NAMES, default="nodes")
    p.add_argument("--engine", choices=variants.ENGINE_NAMES, default="cycles")
    p.add_argument("-o", "--output", required=True, metavar="OUT_DIR")
    p.add_argument("--demo", choices=DEMOS, help="use a built-in scene instead of a .blend")
    p.add_argument("--resolution", nargs=2, type=int, metavar=("W", "H"))
    p.add_argument("--samples", type=int, default=1, metavar="N",
                   help="samples per pixel (a square: 1, 4, 9, ...); 1 samples pixel centres")
    p.add_argument("--verbose", action="store_true",
                   help="list every render setting changed for the study, and why")
    args = p.parse_args(argv)
    # the CLI's own checks, so that a direct call is refused the same way
    check_render_request(args.blend, args.demo, args.backend, args.engine, args.resolution,
                         args.samples)
    return args


# --- demo scenes --------------------------------------------------------------------------------

def _look_at(obj, target):
    from mathutils import Vector

    direction = Vector(target) - obj.location
    obj.rotation_euler = direction.to_track_quat("-Z", "Y").to_euler()


def _smooth(obj):
    obj.data.polygons.foreach_set("use_smooth", [True] * len(obj.data.polygons))
    obj.data.update()


def _demo_material(name, colour):
    mat = bpy.data.materials.new(name)
    mat.diffuse_color = (*colour, 1.0)
    return mat


def build_demo_sphere():
    """A low-poly smooth UV sphere, a smooth ico sphere with non-uniform scale and rotation
    (tests the normal matrix), one point and one sun light, a perspective camera."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    bpy.ops.mesh.primitive_uv_sphere_add(segments=12, ring_count=6, radius=1.0,
                                         location=(-1.25, 0.0, 0.0))
    sphere = bpy.context.object
    sphere.name = "Sphere"
    _smooth(sphere)
    sphere.data.materials.append(_demo_material("Clay", (0.8, 0.35, 0.2)))
    bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=2, radius=1.0, location=(1.3, 0.2, 0.0))
    squashed = bpy.context.object
    squashed.name = "Squashed"
    squashed.scale = (0.55, 1.0, 1.35)
    squashed.rotation_euler = (0.3, 0.2, 0.6)
    _smooth(squashed)
    squashed.data.materials.append(_demo_material("Teal", (0.15, 0.6, 0.55)))

    point = bpy.data.objects.new("Point", bpy.data.lights.new("Point", "POINT"))
    point.location = (2.0, -3.0, 3.0)
    point.data.color = (1.0, 0.95, 0.9)
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    sun.rotation_euler = (0.7, -0.4, 0.3)
    sun.data.color = (0.35, 0.4, 0.55)
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    cam.location = (0.3, -7.0, 2.2)
    for ob in (point, sun, cam):
        scene.collection.objects.link(ob)
    for light in (point, sun):  # c_l = colour: Power 4π² W, Strength π W/m²
        livelinks.set_study_intensity(light.data, 1.0)
    _look_at(cam, (0.0, 0.0, 0.0))
    scene.camera = cam
    scene.render.resolution_x, scene.render.resolution_y = 320, 240
    scene.render.resolution_percentage = 100
    return scene


# --- main ---------------------------------------------------------------------------------------

def _register():
    if hasattr(bpy.types.Material, "phong_study"):
        return
    from . import register

    register()


def run(argv):
    args = parse_args(argv)
    if args.demo == "sphere":
        scene = build_demo_sphere()
    else:
        bpy.ops.wm.open_mainfile(filepath=os.path.abspath(args.blend))
        scene = bpy.context.scene
    _register()
    if args.resolution is not None:
        scene.render.resolution_x, scene.render.resolution_y = args.resolution
        scene.render.resolution_percentage = 100

    from . import preflight, study

    engine, backend = args.engine.upper(), args.backend.upper()
    # The study goes on every mesh visible in renders; everything that can be refused is
    # refused before it is applied, and once more with the study materials it made (whose k_d
    # came from the user's base colours) before anything is rendered or written.
    objects = preflight.rendered_meshes(scene)
    checks = {"backend": backend, "samples": args.samples}
    warnings = preflight.preflight(scene, objects, engine, **checks).check()
    study.apply_study(objects, scene, {"shading_mode": args.mode.upper(), "backend": backend})
    preflight.preflight(scene, objects, engine, **checks).check()
    materials = preflight.study_materials(objects)
    for warning in warnings:
        print(f"warning: {warning}", file=sys.stderr)
    source = f"demo '{args.demo}'" if args.demo else os.path.basename(args.blend)
    width, height = (scene.render.resolution_x * scene.render.resolution_percentage // 100,
                     scene.render.resolution_y * scene.render.resolution_percentage // 100)
    print(f"Phong Study: rendering {source} ({len(objects)} object(s), {len(materials)} "
          f"material(s)) {args.mode} / {args.backend} / {args.engine} at {width}x{height} in "
          f"Blender {bpy.app.version_string}", flush=True)
    result = render_into(scene, os.path.abspath(args.output), engine, args.samples)
    if args.verbose:
        print("Render settings (what and why):")
        for name, value, why in result["settings"]:
            print(f"  {name} = {value!r}: {why}")
    print(f"render: {result['render']} ({result['render_seconds']:.2f} s)")
    print(f"scene files: {result['scene']} (+ .npz); the {len(result['settings'])} render "
          f"settings changed for the study, and why: {result['info']}")
    return 0


def render_into(scene, out_dir, engine, samples):
    """``render.render_study`` into ``out_dir`` through ``render.Staging``: the files appear in
    ``out_dir`` only once all of them are written; on any failure (an interruption included)
    ``out_dir`` is left as it was. Returns the render's result dict with the final paths."""
    from . import render

    with render.Staging(out_dir) as stage:
        result = render.render_study(scene, stage.partial, engine, samples)
        stage.commit()
    return {**result, **{key: stage.final(result[key]) for key in ("render", "scene", "info")}}


def _interrupted(signum, frame):
    raise KeyboardInterrupt


def main(argv=None):
    from . import export, preflight

    bad_input = (UsageError, CLIError, preflight.StudyError, export.ExportError, ValueError,
                 OSError, RuntimeError)
    # SIGTERM (a killed parent, a timeout) takes the same clean way out as Ctrl-C.
    signal.signal(signal.SIGTERM, _interrupted)
    try:
        code = run(sys.argv[1:] if argv is None else argv)
    except bad_input as exc:
        print(f"{PROG}: error: {bad_input_line(exc)}", file=sys.stderr)
        code = 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        code = 130
    return code


def bad_input_line(exc):
    """The one line reporting ``exc``: its whole message on one line (a name may hold a
    newline), without the ``Error: `` Blender puts before the reports bpy.ops raises."""
    from blender_phong.arguments import one_line

    line = one_line(exc)
    return line[len("Error: "):] if line.startswith("Error: ") else line


def finish(code):
    """End this bpy process with exit status ``code``, without running its exit handlers.

    bpy-as-a-module can hang in them after a render or with classes registered (measured with
    bpy 4.5: a static destructor waiting on Blender's delayed-close thread). Every headless
    entry and script ends here, once everything it owes is written: stdout and stderr are
    flushed first, and Blender's session temp folder (``blender_*`` in the system's temp
    folder), which its skipped exit handlers would have removed, is removed here.
    """
    sys.stdout.flush()
    sys.stderr.flush()
    session = bpy.app.tempdir
    if os.path.basename(os.path.normpath(session)).startswith("blender_"):
        shutil.rmtree(session, ignore_errors=True)
    os._exit(code)


if __name__ == "__main__":
    finish(main())
