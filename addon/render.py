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

from . import export, livesync, render_settings

#: Prefix of the folder inside an output folder that a render is written to before its files
#: move into place (``blender-phong render`` removes one that a killed child left).
PARTIAL_PREFIX = ".phong_study-partial-"

RENDER_NAME = "render.exr"
SCENE_NAME = "scene.json"
INFO_NAME = "render.json"


def render_study(scene, out_dir, engine="CYCLES", aa_samples=1, restore=False):
    """Render ``scene`` as a study into ``out_dir``.

    engine : 'CYCLES' | 'EEVEE'; aa_samples : int ≥ 1.
    restore : put the scene's render settings back afterwards (the UI operators want this; a
              headless run on a throw-away copy does not need it).
    Returns a dict: paths ('render', 'scene', 'info'), 'render_seconds', 'export_seconds',
    'settings' (list of [setting, value, why]).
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
        scene.render.filepath = exr_path
        t0 = time.perf_counter()
        bpy.ops.render.render(write_still=True, scene=scene.name)
        render_seconds = time.perf_counter() - t0
        t0 = time.perf_counter()
        depsgraph = bpy.context.evaluated_depsgraph_get()
        export.export_scene(depsgraph, scene, json_path, engine.lower(), aa_samples)
        export_seconds = time.perf_counter() - t0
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
        "render_seconds": render_seconds,
        "export_seconds": export_seconds,
        "render": RENDER_NAME,
        "scene": SCENE_NAME,
        "settings": settings,
    }
    info_path = os.path.join(out_dir, INFO_NAME)
    with open(info_path, "w", encoding="utf-8") as f:
        json.dump(info, f, indent=1)
    return {"render": exr_path, "scene": json_path, "info": info_path,
            "render_seconds": render_seconds, "export_seconds": export_seconds,
            "settings": info["settings"]}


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
        _merge(self.partial, self.out_dir)
        os.rmdir(self.partial)
        self._pending = False

    def __exit__(self, *exc):
        if self._pending:
            self._discard()
        return False

    def _discard(self):
        if self._pending:
            shutil.rmtree(self.partial, ignore_errors=True)
            self._pending = False
        for folder in self._made:
            try:
                os.rmdir(folder)  # only when empty: never a file of the user's
            except OSError:
                break


def _merge(source, target):
    """Move the contents of folder ``source`` into folder ``target``, recursively."""
    for name in sorted(os.listdir(source)):
        src, dst = os.path.join(source, name), os.path.join(target, name)
        if os.path.isdir(src) and os.path.isdir(dst) and not os.path.islink(dst):
            _merge(src, dst)
            os.rmdir(src)
        else:
            os.replace(src, dst)  # refused (OSError) where a folder of the user's has its name
