"""One study render: configure, render to ``render.exr`` (multilayer: Combined + the ambient,
diffuse and specular AOVs), export the evaluator's scene files beside it, and record timings
and the settings report in ``render.json``.

Progress is the caller's to show (the operators show theirs step by step): Blender's progress
API is not nested, so this module does not begin its own.

:class:`Staging` is how every entry (the operators, the headless render) writes into a user's
folder: into a partial folder first, moved into place only once everything is written, so a
refused, failed or cancelled render leaves the folder exactly as it was.
"""

import json
import os
import shutil
import tempfile
import time

import bpy

from . import export, livesync, render_settings, visibility

#: Prefix of the folder inside an output folder that a render is written to before its files
#: move into place (``blender-phong render`` removes one that a killed child left).
PARTIAL_PREFIX = ".phong_study-partial-"

RENDER_NAME = "render.exr"
SCENE_NAME = "scene.json"
INFO_NAME = "render.json"


def render_study(scene, out_dir, engine="CYCLES", aa_samples=1, restore=False, warm=0):
    """Render ``scene`` as a study into ``out_dir``.

    engine : 'CYCLES' | 'EEVEE'; aa_samples : int ≥ 1.
    restore : put the scene's render settings back afterwards (the UI operators want this; a
              headless run on a throw-away copy does not need it).
    warm : render this many more times, unwritten, after the first, and time each: the first
           render of a changed material compiles shaders and evaluates the modifier, so only
           the warm ones say what a mode costs (``blender_phong.cost``).
    Returns a dict: paths ('render', 'scene', 'info'), 'render_seconds' (the first render),
    'warm_seconds' (list, one per warm render), 'export_seconds', 'settings' (list of
    [setting, value, why]).
    """
    if scene != bpy.context.scene:
        # The export evaluates the context's depsgraph; another scene would be described wrongly.
        raise ValueError(f"scene '{scene.name}' is not the active scene: switch to it first")
    # The handlers keep the materials on the scene's lights; a script that renders without an
    # event loop in between gets the same (a name comparison when nothing changed).
    livesync.sync_study_lights(scene)
    out_dir = os.path.abspath(bpy.path.abspath(out_dir))
    os.makedirs(out_dir, exist_ok=True)
    exr_path = os.path.join(out_dir, RENDER_NAME)
    json_path = os.path.join(out_dir, SCENE_NAME)
    undo = []
    old_path = scene.render.filepath
    try:
        report = render_settings.configure_study_render(scene, engine, aa_samples, undo=undo)
        # As plain values now: what the study created (its black world) is gone after restore.
        settings = [[name, _jsonable(value), why] for name, value, why in report]
        layer = visibility.render_layer(scene)
        # The scene files first, from the depsgraph Blender evaluates for this very render
        # (the settings above included): what the render shows is what they describe.
        t0 = time.perf_counter()
        export.export_scene(scene, json_path, engine.lower(), aa_samples, layer)
        export_seconds = time.perf_counter() - t0
        scene.render.filepath = literal_path(exr_path)
        t0 = time.perf_counter()
        bpy.ops.render.render(write_still=True, scene=scene.name)
        render_seconds = time.perf_counter() - t0
        warm_seconds = []
        for _ in range(int(warm)):
            t0 = time.perf_counter()
            bpy.ops.render.render(write_still=False, scene=scene.name)
            warm_seconds.append(time.perf_counter() - t0)
    finally:
        scene.render.filepath = old_path
        if restore:
            render_settings.restore_settings(undo)
    if not os.path.isfile(exr_path):
        raise RuntimeError(f"Blender finished the render but wrote no file at {exr_path}")
    info = {
        "blender": bpy.app.version_string,
        "engine": engine.lower(),
        "aa_samples": int(aa_samples),
        "resolution": [scene.render.resolution_x * scene.render.resolution_percentage // 100,
                       scene.render.resolution_y * scene.render.resolution_percentage // 100],
        "view_layer": layer.name,
        "render_seconds": render_seconds,
        "warm_seconds": warm_seconds,
        "export_seconds": export_seconds,
        "render": RENDER_NAME,
        "scene": SCENE_NAME,
        "settings": settings,
    }
    info_path = os.path.join(out_dir, INFO_NAME)
    with open(info_path, "w", encoding="utf-8") as f:
        json.dump(info, f, indent=1)
    return {"render": exr_path, "scene": json_path, "info": info_path,
            "render_seconds": render_seconds, "warm_seconds": warm_seconds,
            "export_seconds": export_seconds, "settings": info["settings"]}


def literal_path(path):
    """``path`` as Blender's render output path reads it literally. Blender (4.5 and 5.x)
    expands path templates there, ``{blend_name}``: a folder named ``a{b}`` is refused ("Unknown
    variable"), and ``a{{b}}`` is written to ``a{b}``; ``{{`` and ``}}`` stand for the braces.
    (``#`` is a frame number only in the file's own name, which is ``render.exr``.)"""
    return path.replace("{", "{{").replace("}", "}}")


def _jsonable(value):
    if isinstance(value, (bool, int, float, str)) or value is None:
        return value
    if isinstance(value, bpy.types.ID):
        return value.name
    try:
        return [float(x) for x in value]
    except TypeError:
        return str(value)


class Staging:
    """Write into ``out_dir`` all or nothing: ``with Staging(out_dir) as stage:`` makes
    ``out_dir`` (and the folders above it that are missing) and a partial folder inside it,
    ``stage.partial``, to write into. ``stage.commit()`` moves what the partial folder holds into
    ``out_dir`` (subfolders merged, files of the same name replaced: an earlier result stays
    until the new one is complete). Leaving the block without a commit, by an error, a reported
    failure or an interruption (Ctrl-C, Esc's ``GeneratorExit`` in a stepped operator), removes
    the partial folder and every folder this made, so ``out_dir`` is as it was.

    out_dir : an absolute path (``bpy.path.abspath`` first for a ``//`` path).
    """

    def __init__(self, out_dir):
        self.out_dir = os.path.abspath(out_dir)
        self.partial = None
        self._pending = False  # the partial folder exists and is not committed
        self._made = []  # the folders this made, the deepest first

    def __enter__(self):
        folder = self.out_dir
        while not os.path.isdir(folder):
            self._made.append(folder)
            folder = os.path.dirname(folder)
        try:
            os.makedirs(self.out_dir, exist_ok=True)
            self.partial = tempfile.mkdtemp(prefix=PARTIAL_PREFIX, dir=self.out_dir)
            self._pending = True
        except BaseException:
            self._discard()
            raise
        return self

    def path(self, *parts):
        """A path inside the partial folder."""
        return os.path.join(self.partial, *parts)

    def final(self, path):
        """Where ``path`` (inside the partial folder) is once committed."""
        return os.path.join(self.out_dir, os.path.relpath(path, self.partial))

    def commit(self):
        _drop_stale_reports(self.partial, self.out_dir)
        _merge(self.partial, self.out_dir)
        os.rmdir(self.partial)
        self._pending = False

    def __exit__(self, *exc):
        if self._pending:
            self._discard()
        return False

    def discard(self):
        """Leave ``out_dir`` as it was now, without a commit (a signal stopping the run)."""
        self._discard()

    def _discard(self):
        if self._pending:
            shutil.rmtree(self.partial, ignore_errors=True)
            self._pending = False
        for folder in self._made:
            try:
                os.rmdir(folder)  # only when empty: never a file of the user's
            except OSError:
                break


def _drop_stale_reports(source, target):
    """A new render supersedes the verify report beside the old one: for every folder of
    ``source`` holding a render, the report files (``blender_phong.cli.REPORT_FILES``) in the
    report folder beside it in ``target`` go (the folder too, once empty); a report made with
    the new render, if any, moves in afterwards. Nothing else there is touched."""
    from blender_phong.cli import REPORT_FILES, REPORT_FOLDER

    for folder, _, files in os.walk(source):
        if RENDER_NAME not in files:
            continue
        report = os.path.join(target, os.path.relpath(folder, source), REPORT_FOLDER)
        if not os.path.isdir(report) or os.path.islink(report):
            continue
        for name in REPORT_FILES:
            path = os.path.join(report, name)
            if os.path.isfile(path) or os.path.islink(path):
                os.remove(path)
        try:
            os.rmdir(report)
        except OSError:
            pass  # files of the user's own stay, and so does the folder


def _merge(source, target):
    """Move the contents of folder ``source`` into folder ``target``, recursively."""
    for name in sorted(os.listdir(source)):
        src, dst = os.path.join(source, name), os.path.join(target, name)
        if os.path.isdir(src) and os.path.isdir(dst) and not os.path.islink(dst):
            _merge(src, dst)
            os.rmdir(src)
        else:
            os.replace(src, dst)  # refused (OSError) where a folder of the user's has its name
