"""Last Result belongs to one run: what the last Render Study, Render Comparison or Verify was,
and whether it still describes the scene.

``record`` writes a run into ``scene.phong_study`` and clears what the run before left (a Render
Study after a Verify shows no verdict). With it goes the run's *key*: what its picture depended
on (the study objects, their modes, backends and materials, the engine and samples, and a
digest of the geometry, transforms, lights and camera). ``stale_reason`` compares the key with
the scene now and names the first thing that differs, so the panel marks the result out of date
the moment the scene, the mode or the study changes (and after Restore leaves no study object),
in this session or in a reopened file. A result whose files are gone (a file saved elsewhere,
a folder deleted) says so too; on loading a file such a result is cleared (``load_post``).
"""

import hashlib
import json
import os
import time

import bpy
from bpy.app.handlers import persistent

from blender_phong import variants

#: The runs Last Result can show (``scene.phong_study.result_kind``).
RENDER = "Render Study"
COMPARISON = "Render Comparison"
VERIFY = "Verify"

#: Float digits kept in the key: far below any change a person makes, above float32 noise.
_DIGITS = 6

#: Key parts a run of each kind does not depend on (a comparison renders all three modes).
_IGNORED = {COMPARISON: ("mode",)}


def _round(values):
    return tuple(round(float(v), _DIGITS) for v in values)


def _matrix(ob):
    # matrix_basis follows a changed location at once; matrix_world (parents, constraints)
    # after the next depsgraph update, which the GUI runs before every redraw.
    return tuple(_round(row) for m in (ob.matrix_basis, ob.matrix_world) for row in m)


def _geometry(ob, digest):
    mesh = ob.data
    digest.update(f"{ob.name}:{len(mesh.vertices)}:{len(mesh.polygons)}".encode())
    # Bulk reads (foreach_get): the panel computes this on every redraw, and a Python loop
    # over a 130k-vertex sphere's faces took 25 ms of the 31 ms it then cost.
    import numpy as np
    co = np.empty(3 * len(mesh.vertices), dtype=np.float32)
    mesh.vertices.foreach_get("co", co)
    digest.update(co.tobytes())
    smooth = np.empty(len(mesh.polygons), dtype=bool)
    mesh.polygons.foreach_get("use_smooth", smooth)
    digest.update(smooth.tobytes())


def _lights(scene):
    found = []
    for ob in sorted(scene.objects, key=lambda o: o.name):
        if ob.type != "LIGHT" or ob.hide_render:
            continue
        data = ob.data
        extra = getattr(data, "phong_study", None)
        found.append((ob.name, data.type, _matrix(ob), _round(data.color),
                      round(float(data.energy), _DIGITS),
                      repr({k: (tuple(getattr(extra, k)) if hasattr(getattr(extra, k), "__len__")
                                else getattr(extra, k))
                            for k in extra.bl_rna.properties.keys() if k != "rna_type"})
                      if extra is not None else ""))
    return found


def _camera(scene):
    cam = scene.camera
    render = scene.render
    size = (render.resolution_x, render.resolution_y, render.resolution_percentage)
    if cam is None:
        return ("", size)
    data = cam.data
    lens = tuple(round(float(getattr(data, k, 0.0)), _DIGITS) for k in
                 ("lens", "ortho_scale", "sensor_width", "sensor_height", "shift_x", "shift_y"))
    return (cam.name, getattr(data, "type", ""), _matrix(cam), lens, size)


def _material_values(material):
    st = material.phong_study
    return (material.name, _round(st.ambient), _round(st.diffuse), _round(st.specular),
            round(float(st.exponent), _DIGITS), st.specular_model)


def study_key(scene):
    """What a study run of ``scene`` depends on now: a dict of JSON-able parts, compared part
    by part by :func:`stale_reason`."""
    from . import preflight
    # The quick UI test of what renders, not preflight.study_objects: that one asks a render
    # (visibility.probe registers a render engine), which a panel's draw cannot do ("cannot
    # run in readonly state"), and this key is taken in the panel's draw on every redraw.
    objects = sorted((ob for ob in scene.objects if ob.type == "MESH" and preflight.renders(ob)
                      and any(s.material is not None and s.material.phong_study.is_study
                              for s in ob.material_slots)), key=lambda ob: ob.name)
    materials = preflight.study_materials(objects)
    settings = scene.phong_study
    digest = hashlib.sha1()
    for ob in objects:
        digest.update(repr(_matrix(ob)).encode())
        _geometry(ob, digest)
    digest.update(repr(_lights(scene)).encode())
    digest.update(repr(_camera(scene)).encode())
    return {
        "objects": [ob.name for ob in objects],
        "mode": sorted({m.phong_study.shading_mode for m in materials}),
        "backend": sorted({m.phong_study.backend for m in materials}),
        "engine": settings.engine,
        "samples": settings.aa_samples,
        "materials": hashlib.sha1(repr([_material_values(m) for m in materials])
                                  .encode()).hexdigest(),
        "scene": digest.hexdigest(),
    }


def _names(choices, idents):
    return ", ".join(variants.label(choices, i).split(" ")[0] for i in idents) or "none"


def describe(key, kind):
    """The run's one line: "Verify · Phong · Nodes · Cycles"."""
    parts = [kind]
    if kind != COMPARISON:
        parts.append(_names(variants.MODES, key.get("mode", [])))
    parts.append(_names(variants.BACKENDS, key.get("backend", [])))
    parts.append(variants.label(variants.ENGINES, key["engine"]) if key.get("engine") else "")
    return " · ".join(p for p in parts if p)


def record(scene, kind, key, **values):
    """Make ``kind``'s run (key: :func:`study_key` taken before it rendered) the one Last Result
    shows. values: the run's own fields of ``scene.phong_study`` (``passed``, ``max_error``,
    ``within_share``, ``render_time``, ``report_path``, ``summary``, ``render_path``,
    ``comparison_path``); every other result field is cleared."""
    clear(scene)
    settings = scene.phong_study
    settings.has_result = True
    settings.result_kind = kind
    settings.result_key = json.dumps(key, sort_keys=True)
    settings.result_when = time.strftime("%Y-%m-%d %H:%M")
    settings.last_mode = describe(key, kind)
    for name, value in values.items():
        setattr(settings, name, value)


#: The result fields of ``scene.phong_study`` and their empty values.
_FIELDS = {"has_result": False, "result_kind": "", "result_key": "", "result_when": "",
           "last_mode": "", "passed": False, "max_error": 0.0, "within_share": 0.0,
           "render_time": 0.0, "report_path": "", "summary": "", "render_path": "",
           "comparison_path": ""}


def clear(scene):
    """Last Result shows nothing."""
    settings = scene.phong_study
    for name, value in _FIELDS.items():
        setattr(settings, name, value)


def files(scene):
    """The files the last run wrote (absolute paths): report, render, comparison image."""
    settings = scene.phong_study
    return [bpy.path.abspath(p) for p in (settings.report_path, settings.render_path,
                                          settings.comparison_path) if p]


def stale_reason(scene):
    """Why Last Result no longer describes ``scene`` (one short line), or None while it does."""
    settings = scene.phong_study
    if not settings.has_result:
        return None
    try:
        then = json.loads(settings.result_key)
    except ValueError:
        then = {}
    if not then:
        return "From an older version of the add-on"
    now = study_key(scene)
    if not now["objects"]:
        return "No study object now"
    ignored = _IGNORED.get(settings.result_kind, ())
    if "mode" not in ignored and now["mode"] != then.get("mode"):
        return f"The mode is {_names(variants.MODES, now['mode'])} now"
    if now["backend"] != then.get("backend"):
        return f"The backend is {_names(variants.BACKENDS, now['backend'])} now"
    if now["engine"] != then.get("engine"):
        return f"The engine is {variants.label(variants.ENGINES, now['engine'])} now"
    if now["objects"] != then.get("objects"):
        return "The study objects changed"
    if now["materials"] != then.get("materials"):
        return "The study material changed"
    if now["samples"] != then.get("samples"):
        return "The samples changed"
    if now["scene"] != then.get("scene"):
        return "The scene changed"
    if not all(os.path.exists(p) for p in files(scene)):
        return "Its files are gone"
    return None


@persistent
def _on_load(_filepath):
    # A result whose files are not there (the file was saved elsewhere, or its folder deleted)
    # does not come along into the session: there is nothing left it could show.
    for scene in bpy.data.scenes:
        settings = getattr(scene, "phong_study", None)
        if settings is not None and settings.has_result and \
                not all(os.path.exists(p) for p in files(scene)):
            clear(scene)


def register():
    bpy.app.handlers.load_post.append(_on_load)


def unregister():
    if _on_load in bpy.app.handlers.load_post:
        bpy.app.handlers.load_post.remove(_on_load)
