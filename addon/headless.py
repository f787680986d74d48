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
import contextlib
import os
import shutil
import signal
import sys

import bpy

from blender_phong import variants
from blender_phong.arguments import CLIError, check_render_request
from blender_phong.children import RESULT_ENV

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
    realized = realize_instances(scene)
    objects = preflight.rendered_meshes(scene)
    checks = {"backend": backend, "samples": args.samples}
    warnings = preflight.preflight(scene, objects, engine, **checks).check()
    study.apply_study(objects, scene, {"shading_mode": args.mode.upper(), "backend": backend})
    preflight.preflight(scene, objects, engine, **checks).check()
    materials = preflight.study_materials(objects)
    for warning in warnings:
        print(f"warning: {warning}", file=sys.stderr)
    if realized:
        print(f"Phong Study: made {realized} instance(s) real in this copy of the file (the "
              "study lights each object where it stands)", flush=True)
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


def realize_instances(scene):
    """Make every instance the render shows real (Object › Apply › Make Instances Real), in
    this throw-away copy of the file: the study's modifier lights each object where it stands,
    so each instance needs an object of its own. Returns how many instances were made real;
    instances left (an instancer Blender cannot make real) are refused by preflight."""
    from . import preflight, visibility

    seen = preflight.shown(scene)
    parents = sorted({d.parent for d in seen.meshes + seen.others if d.is_instance},
                     key=lambda ob: ob.name)
    count = sum(1 for d in seen.meshes + seen.others if d.is_instance)
    if not parents:
        return 0
    layer = scene.view_layers[seen.view_layer]
    with bpy.context.temp_override(scene=scene, view_layer=layer,
                                   selected_editable_objects=parents,
                                   selected_objects=parents, active_object=parents[0],
                                   object=parents[0]):
        bpy.ops.object.duplicates_make_real()
    # Blender leaves a geometry-nodes instancer as it was (its copies are made, its instances
    # stay): where it draws nothing of its own, it stops rendering, so the copies stand in
    # for it; one that also draws faces of its own keeps its instances and is refused.
    faces = visibility.probe(scene, lambda depsgraph: visibility.collect(
        depsgraph, scene, read_mesh=lambda ob: len(ob.data.polygons)))
    own = {d.object: d.mesh for d in faces.meshes if not d.is_instance}
    still = {d.parent for d in faces.meshes + faces.others if d.is_instance}
    for ob in still:
        if ob.type == "MESH" and any(m.type == "NODES" for m in ob.modifiers) and \
                not own.get(ob):
            ob.hide_render = True
        # particles: their copies stand in for them where the viewport shows as many as the
        # render (Make Instances Real reads the viewport's); the emitter then renders as it did
        systems = [m for m in ob.modifiers if m.type == "PARTICLE_SYSTEM"]
        if systems and all(m.particle_system.settings.display_percentage == 100
                           and m.particle_system.settings.child_type == "NONE"
                           for m in systems):
            for m in systems:
                m.show_render = False
            if not ob.show_instancer_for_render:
                ob.hide_render = True
    return count


def render_into(scene, out_dir, engine, samples):
    """``render.render_study`` into ``out_dir`` through ``render.Staging``: the files appear in
    ``out_dir`` only once all of them are written; on any failure (an interruption included)
    ``out_dir`` is left as it was. Returns the render's result dict with the final paths."""
    from . import render

    with render.Staging(out_dir) as stage:
        # the CLI removes exactly this folder if the run ends before it is committed (a child
        # killed outright cannot do it itself), so it never needs a copy of the folder's name
        _report(f"partial {stage.partial}")
        _STAGES.append(stage)
        try:
            result = render.render_study(scene, stage.partial, engine, samples)
            with _signals_held():  # a signal now waits until the study is in place
                stage.commit()
                _report("committed")
        finally:
            _STAGES.remove(stage)
    return {**result, **{key: stage.final(result[key]) for key in ("render", "scene", "info")}}


#: The signals that stop a headless run (``blender_phong.children.STOP_SIGNALS``).
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

#: The render folders being written (``render.Staging``), discarded when a signal stops the run.
_STAGES = []


def _stop_now(signum, frame):
    """End at once on SIGINT, SIGTERM or SIGHUP, leaving the output folder as it was.

    Raising KeyboardInterrupt is not enough: the handler runs wherever Python runs next, often
    inside one of Blender's callbacks (Cycles' ``engine.render``), which prints the exception
    and goes on rendering, so the study was written after all. Never inside a commit: that
    holds the signals (:func:`_signals_held`) until the study is complete.
    """
    for stage in list(_STAGES):
        stage.discard()
    if not os.environ.get(RESULT_ENV):  # run by hand: the CLI, its parent, says it otherwise
        name = signal.Signals(signum).name
        print(f"{PROG}: error: stopped by {name}: the output folder is as it was",
              file=sys.stderr)
    _remove_session_folder()
    os._exit(2)


@contextlib.contextmanager
def _signals_held():
    """Block :data:`STOP_SIGNALS` for the block: one that comes meanwhile arrives after it."""
    old = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _report(line):
    """One line for the CLI that started this run (``blender_phong.children.RESULT_ENV``)."""
    path = os.environ.get(RESULT_ENV)
    if path:
        with open(path, "a", encoding="utf-8") as f:
            f.write(line + "\n")


def main(argv=None):
    from . import export, preflight

    bad_input = (UsageError, CLIError, preflight.StudyError, export.ExportError, ValueError,
                 OSError, RuntimeError)
    # Ctrl-C, a killed parent, a timeout, a closed terminal: end now, the folder as it was
    for signum in STOP_SIGNALS:
        signal.signal(signum, _stop_now)
    try:
        code = run(sys.argv[1:] if argv is None else argv)
    except BrokenPipeError:
        _quiet_stdout()
        print(f"{PROG}: error: {CLOSED_STDOUT}", file=sys.stderr)
        code = 2
    except bad_input as exc:
        print(f"{PROG}: error: {bad_input_line(exc)}", file=sys.stderr)
        code = 2
    return code


#: The one line for a closed stdout (``blender-phong render ... | head -1``).
CLOSED_STDOUT = "stdout was closed (a closed pipe) before all output was written"


def _quiet_stdout():
    """Point stdout at /dev/null: what Python still holds for a closed pipe goes nowhere
    instead of failing again at exit."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass
    finally:
        os.close(devnull)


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
    folder), which its skipped exit handlers would have removed, is removed here. Last,
    ``exit CODE`` goes to the CLI that started this process (``phong_cli.blender_runner``'s
    ``finished``: a status without that line is a program that is not Blender, or one that
    died).
    """
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe: its one line is already on stderr
            if stream is sys.stdout:
                _quiet_stdout()
    _remove_session_folder()
    try:
        _report(f"exit {code}")
    except OSError:
        pass
    os._exit(code)


def _remove_session_folder():
    session = bpy.app.tempdir
    if os.path.basename(os.path.normpath(session)).startswith("blender_"):
        shutil.rmtree(session, ignore_errors=True)


if __name__ == "__main__":
    finish(main())
