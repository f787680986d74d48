"""Everything a study refuses or warns about, decided before anything changes.

``preflight(scene, objects, engine)`` is the one check. Apply (``study.apply_study``), the render
operators, the headless entry and the classroom demos call it with what they are about to do;
it returns a :class:`Preflight` with the refusals (each names the object, light, material or
setting and says what to do) and the warnings (the work goes ahead). It reads Blender data and
never changes it, so a refused call leaves the file as it was; ``Preflight.check()`` raises
:class:`StudyError`, which the operators turn into ``self.report({'ERROR'}, ...)`` and
``{'CANCELLED'}`` and the headless entry into one stderr line and exit status 2.
"""

import errno
import math
import os
import tempfile
from dataclasses import dataclass, field
from types import SimpleNamespace

import bpy
import numpy as np

from blender_phong import limits, variants

from . import environment, render_settings, visibility
from .livelinks import (
    light_linking_error,
    rendered_lights,
    study_color,
    study_intensity,
    study_lights,
    unsupported_lights,
)

#: Object types Blender can turn into a mesh; refused with the menu path to convert them.
CONVERTIBLE = {"CURVE": "curve", "SURFACE": "surface", "FONT": "text", "META": "metaball",
               "CURVES": "hair curves", "GPENCIL": "grease pencil",
               "GREASEPENCIL": "grease pencil"}

#: Object types that Cycles or EEVEE draw without being meshes; the evaluator would miss them.
_DRAWN_NON_MESH = {"CURVES": "hair curves", "POINTCLOUD": "point cloud", "VOLUME": "volume",
                   "GPENCIL": "grease pencil", "GREASEPENCIL": "grease pencil"}

#: At most this many refusals are spelled out in the one line of a refused call.
SHOWN_REFUSALS = 3


class StudyError(Exception):
    """Bad input. The message names the object (or scene, material, folder) and what to do."""


@dataclass
class Preflight:
    """What :func:`preflight` found: refusals stop the call, warnings are shown and it goes on."""

    refusals: list = field(default_factory=list)
    warnings: list = field(default_factory=list)

    def check(self):
        """Raise :class:`StudyError` (one line, the first refusals) if anything was refused;
        else return the warnings."""
        if self.refusals:
            shown = "; ".join(self.refusals[:SHOWN_REFUSALS])
            more = len(self.refusals) - SHOWN_REFUSALS
            raise StudyError(shown + (f"; and {more} more" if more > 0 else ""))
        return self.warnings


# --- what the study covers ------------------------------------------------------------------

def study_materials(objects):
    """The distinct study materials in ``objects``' slots, in name order."""
    found = {slot.material for ob in objects if ob.type == "MESH" for slot in ob.material_slots
             if slot.material is not None and slot.material.phong_study.is_study}
    return sorted(found, key=lambda m: m.name)


def renders(ob):
    """Whether ``ob`` is visible in renders by its own flag and its collections' (a quick test
    for the UI; what a render shows is :func:`visibility.shown`'s answer)."""
    return not ob.hide_render and not any(c.hide_render for c in ob.users_collection)


def shown(scene, engine=None):
    """What a study render of ``scene`` shows (:func:`visibility.shown`), or an empty answer
    when Blender would render nothing: no camera (refused by name: :func:`_camera_checks`), or
    a render setting refused by ``render_settings.refusals`` (an empty border: "Image too
    small")."""
    if scene.camera is None or render_settings.refusals(scene, engine):
        return visibility.Shown(view_layer=visibility.render_layer(scene).name)
    return visibility.shown(scene, engine=engine)


def study_objects(scene, seen=None):
    """The mesh objects the render shows that show a study material, in name order."""
    return [ob for ob in rendered_meshes(scene, seen)
            if any(s.material is not None and s.material.phong_study.is_study
                   for s in ob.material_slots)]


def rendered_meshes(scene, seen=None):
    """The mesh objects a render of ``scene`` shows as themselves (not holdouts), in name order:
    what a study render shows, and what the headless entry applies the study to.

    seen : a :func:`shown` answer to reuse (default: asked now)."""
    return (seen if seen is not None else shown(scene)).objects()


def linked_library(id_block):
    """The library file path ``id_block`` is linked from (and not overridden), or None."""
    if id_block is None or id_block.library is None:
        return None
    return id_block.library.filepath


def output_folder(scene):
    """The study's output folder as an absolute path, checked writable but not made: a render
    makes it (``render.Staging``), and a refused or failed one leaves the disk as it was.

    Raises StudyError when it is relative to an unsaved file or cannot be written (checked in
    the nearest folder above it that exists, when it does not exist yet).
    """
    raw = scene.phong_study.output_dir
    if not raw:
        raise StudyError("The Phong Study output folder is empty: choose a folder in the "
                         "Phong panel (Output Folder)")
    if raw.startswith("//") and not bpy.data.filepath:
        raise StudyError(f"The output folder {quoted(raw)} is relative to the .blend file, which "
                         "is not saved yet: save the file or choose an absolute folder")
    path = os.path.abspath(bpy.path.abspath(raw))
    existing = path
    while not os.path.lexists(existing):
        existing = os.path.dirname(existing)
    try:
        if not os.path.isdir(existing):
            raise NotADirectoryError(errno.ENOTDIR, os.strerror(errno.ENOTDIR), existing)
        # an unnamed file where the system supports it, removed on close either way
        with tempfile.TemporaryFile(dir=existing):
            pass
    except OSError as exc:
        raise StudyError(f"The output folder {quoted(str(path))} is not writable "
                         f"({exc.strerror}): choose "
                         "another folder in the Phong panel (Output Folder)") from exc
    return path


# --- the one check ----------------------------------------------------------------------------

def preflight(scene, objects, engine, backend=None, samples=None, verify=False, seen=None):
    """Every refusal and warning for a study call on ``scene``.

    objects : the mesh objects the call is about to give the study or render: the selection for
        Apply, the scene's study objects (:func:`study_objects`) for a render as the study
        stands, every mesh visible in renders (:func:`rendered_meshes`) for the headless entry,
        which applies the study to all of them and renders.
    engine : 'CYCLES' or 'EEVEE' when a render follows; None for Apply alone (no render, so
        only the objects and the values they would be built with are checked, and the lights
        are warnings).
    backend : 'NODES' or 'OSL' when the call builds every study material with that backend (the
        headless entry's ``--backend``); None: each material keeps its own.
    samples : the anti-aliasing samples of the render (default: the scene's AA Samples).
    verify : the render is verified, with the scene's tolerance.
    seen : what the render shows (:func:`shown`), when the caller has asked already.
    Returns a :class:`Preflight`.
    """
    found = Preflight()
    objects = list(objects)
    if engine is None:
        _apply_checks(scene, objects, found)
    else:
        engine = engine.upper()
        _camera_checks(scene, found)
        found.refusals += render_settings.refusals(scene, engine)
        if seen is None:
            seen = shown(scene, engine)
        _light_checks(scene, found)
        _object_checks(scene, objects, engine, backend, seen, found)
        _settings_checks(scene, objects, engine,
                         scene.phong_study.aa_samples if samples is None else samples,
                         verify, found)
    for material in study_materials(objects):
        if (msg := material_value_error(material)) is not None:
            found.refusals.append(msg)
    return found


def _apply_checks(scene, objects, found):
    if not objects:
        found.refusals.append("No object selected: select one or more mesh objects in the 3D "
                              "Viewport, then apply the study")
    found.refusals += [msg for ob in objects if (msg := object_refusal(ob)) is not None]
    if not study_lights(scene):
        found.warnings.append(f"Scene {quoted(scene.name)} has no point or sun light: the formula "
                              "sums over lights (ambient included), so the study renders black "
                              "until you add one")
    for ob in unsupported_lights(scene):
        found.warnings.append(f"Light {quoted(ob.name)} is {_a(ob.data.type.lower())} light, which "
                              "the study ignores: change it to Point or Sun")


def _camera_checks(scene, found):
    refuse = found.refusals.append
    cam = scene.camera
    if cam is None:
        refuse(f"Scene {quoted(scene.name)} has no active camera: add a camera and make it active "
               "(View › Cameras › Set Active Object as Camera)")
    elif cam.type != "CAMERA":
        refuse(f"The scene's camera {quoted(cam.name)} is {_a(cam.type.lower())} object, not a "
               "camera: make a camera active (View › Cameras › Set Active Object as Camera)")
    elif cam.data.type not in ("PERSP", "ORTHO"):
        kind = {"PANO": "panoramic"}.get(cam.data.type, cam.data.type.lower())
        refuse(f"Camera {quoted(cam.name)} is {kind}: the study projects through perspective "
               "and orthographic cameras only, so set its type to one of them")
    elif limits.is_singular(_linear(cam.matrix_world)):
        refuse(f"Camera {quoted(cam.name)} has a zero scale: give it a non-zero scale (the study "
               "ignores a camera's scale, but needs its axes)")


def _light_checks(scene, found):
    refuse = found.refusals.append
    bad_lights = unsupported_lights(scene)
    if bad_lights:
        names = ", ".join(f"{quoted(ob.name)} ({ob.data.type.lower()})" for ob in bad_lights)
        refuse(f"Unsupported light {names}: the study lights with point and sun lights only, "
               "so change its type or disable it in renders")
    for ob in study_lights(scene):
        if (msg := light_value_error(ob)) is not None:
            refuse(msg)
    found.refusals += rendered_lights(scene)[1]
    if not study_lights(scene):
        found.warnings.append(f"Scene {quoted(scene.name)} has no point or sun light: the render "
                              "is black (the formula sums over lights, ambient included)")


def _object_checks(scene, objects, engine, backend, seen, found):
    refuse = found.refusals.append
    meshes = seen.objects()
    if not meshes and scene.camera is not None and not found.refusals:
        refuse(f"Scene {quoted(scene.name)} has no mesh object visible in renders (view layer "
               f"{quoted(seen.view_layer)}): add one, or enable one in renders")
    elif meshes and not objects:
        refuse(f"No object in scene {quoted(scene.name)} shows a Phong Study material: select mesh "
               "objects and click Apply Study first")
    found.refusals += [msg for ob in objects if (msg := object_refusal(ob)) is not None]
    covered = set(objects)
    for ob in meshes:
        if ob not in covered:
            refuse(f"Mesh {quoted(ob.name)} shows no Phong Study material, so the evaluator cannot "
                   "reproduce it: apply the study to it or disable it in renders")
        elif _mixes_materials(ob):
            refuse(f"Mesh {quoted(ob.name)} mixes study and other materials: apply the study to it "
                   "again so every slot shows a study material")
        elif (msg := geometry_error(ob)) is not None:
            refuse(msg)
    for ob in sorted({d.object for d in seen.meshes if d.holdout and not d.is_instance},
                     key=lambda o: o.name):
        if (msg := geometry_error(ob)) is not None:
            refuse(msg)
    if (msg := drawn_non_mesh_error(seen)) is not None:
        refuse(msg)
    found.refusals += instance_errors(seen)
    found.refusals += shadow_catcher_errors(seen)
    for material in study_materials(objects):
        if (backend or material.phong_study.backend) == "OSL":
            if not variants.renders_in("osl", engine):
                refuse(f"Material {quoted(material.name)} uses the OSL backend, which EEVEE cannot "
                       "run: set its backend to Nodes or the engine to Cycles")
            elif (why := environment.osl_unavailable_reason()) is not None:
                refuse(f"Material {quoted(material.name)} uses the OSL backend, but {why}: set its "
                       "backend to Nodes")


def _settings_checks(scene, objects, engine, samples, verify, found):
    """The render's size, samples, the formula's range in the engine's film, the tolerance."""
    refuse = found.refusals.append
    if (msg := limits.samples_refusal("AA Samples", samples)) is not None:
        refuse(msg + " (Phong panel › Render & Verify)")
    r = scene.render
    w = r.resolution_x * r.resolution_percentage // 100
    h = r.resolution_y * r.resolution_percentage // 100
    size = f"{r.resolution_x}x{r.resolution_y} at {r.resolution_percentage}%"
    if min(w, h) < limits.MIN_RENDER_SIDE:
        refuse(f"The render size {size} is {w}x{h} pixels: Blender renders at least "
               f"{limits.MIN_RENDER_SIDE} a side, so raise the resolution or its percentage "
               "(Output Properties › Format)")
    elif max(w, h) > limits.MAX_SIDE:
        refuse(f"The render size {size} is {w}x{h} pixels, more than Blender renders "
               f"({limits.MAX_SIDE} a side): lower the resolution or its percentage")
    else:
        triangles = sum(len(ob.data.polygons) for ob in objects if ob.type == "MESH")
        if (msg := limits.evaluation_refusal(w, h, triangles, samples)) is not None:
            refuse(f"The render size {size}: {msg}, so Verify could not check it: lower the "
                   "resolution or its percentage")
    lights = [_light_values(ob) for ob in study_lights(scene)]
    materials = [m.phong_study for m in study_materials(objects)
                 if material_value_error(m) is None]
    if all(v is not None for v in lights):
        if (msg := limits.formula_refusal(lights, materials, engine.lower())) is not None:
            refuse(f"Scene {quoted(scene.name)}: {msg}")
    if verify:
        settings = scene.phong_study
        tol = settings.tolerance
        if not settings.use_engine_tolerance and not (0.0 < tol <= limits.MAX_TOLERANCE):
            refuse(f"The Verify tolerance {tol:g} is not a number > 0 and at most "
                   f"{limits.MAX_TOLERANCE:.3g}: set one in the Phong panel, or tick Engine "
                   "Tolerance")


def _linear(matrix_world):
    """The 3 × 3 linear part of a Blender matrix, as rows."""
    return [list(row)[:3] for row in list(matrix_world)[:3]]


def _light_values(ob):
    """The light's (colour, intensity, attenuation) as the formula reads them, or None when a
    value is not a finite number ≥ 0 (:func:`light_value_error` names it)."""
    data = ob.data
    st = data.phong_study
    color = study_color(data)
    intensity = study_intensity(data)
    attenuation = tuple(float(x) for x in st.attenuation) if st.use_attenuation and \
        data.type != "SUN" else None
    values = color + (intensity,) + (attenuation or ())
    if not all(math.isfinite(x) and x >= 0.0 for x in values):
        return None
    return SimpleNamespace(color=color, intensity=intensity, attenuation=attenuation)


def light_value_error(ob):
    """Why light ``ob``'s values cannot be studied (NaN, negative, inf, a zero k_c, a zero
    scale, light linking), or None."""
    data = ob.data
    st = data.phong_study
    power = "Strength" if data.type == "SUN" else "Power"
    for name, values in (("colour", study_color(data)),
                         (f"{power} × 2^Exposure", (float(data.energy) * 2.0 ** data.exposure,))):
        if not all(math.isfinite(x) and x >= 0.0 for x in values):
            shown = ", ".join(f"{x:g}" for x in values)
            return (f"Light {quoted(ob.name)} has {name} ({shown}): set a finite value ≥ 0 "
                    "(Light Properties)")
    if (msg := light_linking_error(ob)) is not None:
        return msg
    if st.use_attenuation and data.type != "SUN":
        k = tuple(st.attenuation)
        if not all(math.isfinite(x) and x >= 0.0 for x in k) or not k[0] > 0.0:
            shown = ", ".join(f"{x:g}" for x in k)
            return (f"Light {quoted(ob.name)} has attenuation k_c, k_l, k_q = ({shown}): set "
                    "finite values ≥ 0 with k_c > 0 (the light at distance 0 is c_l / k_c), or "
                    "turn attenuation off (Light Properties › Phong Study)")
    if limits.is_singular(_linear(ob.matrix_world)):
        return (f"Light {quoted(ob.name)} has a zero scale: give it a non-zero scale, or disable "
                "it in renders")
    return None


def geometry_error(ob):
    """Why mesh ``ob``'s geometry cannot be studied (a zero scale, a vertex at NaN or inf), or
    None. (Modifiers that render differently from the viewport are followed: the export reads
    the render depsgraph's mesh.)"""
    if limits.is_singular(_linear(ob.matrix_world)):
        return (f"Mesh {quoted(ob.name)} has a zero scale: its normals cannot be transformed, so "
                "give it a non-zero scale or disable it in renders")
    mesh = ob.data
    co = np.zeros(len(mesh.vertices) * 3, dtype=np.float64)
    mesh.vertices.foreach_get("co", co)
    if not np.all(np.isfinite(co)):
        bad = int(np.flatnonzero(~np.isfinite(co.reshape(-1, 3)).all(axis=1))[0])
        at = tuple(float(x) for x in co.reshape(-1, 3)[bad])
        return (f"Mesh {quoted(ob.name)} has vertex {bad} at {at}: move "
                "it to a finite position (or delete it) in Edit Mode")
    return None


def instance_errors(seen, most=SHOWN_REFUSALS):
    """One refusal per instancer whose mesh instances the camera sees (a collection instance,
    geometry-nodes instances, particles, instanced vertices or faces).

    The study's "Phong Study" modifier lights an object where the object stands (its Self Object
    transform), so an instance drawn elsewhere would show the colours of the original's place.
    ``blender-phong render`` makes the instances real on its own copy of the file first
    (``headless``), so it follows them; in Blender they are made real by the user."""
    found = {}
    for d in seen.meshes + seen.others:
        if not d.is_instance or d.parent.name in found:
            continue
        parent = d.parent
        what = (f"collection {quoted(parent.instance_collection.name)}"
                if parent.instance_type == "COLLECTION" and parent.instance_collection
                else f"{quoted(d.object.name)}")
        found[parent.name] = (f"{quoted(parent.name)} instances {what} in renders: the study "
                              "lights each object where it stands, so it cannot light "
                              "instances: make them real (Object › Apply › Make Instances "
                              f"Real) and apply the study to them, or disable "
                              f"{quoted(parent.name)} in renders (blender-phong render does "
                              "this on its own copy of the file)")
        if len(found) >= most:
            break
    return [found[name] for name in sorted(found)]


def shadow_catcher_errors(seen):
    """Shadow catchers the camera sees: Cycles draws them as the shadows cast on them, which
    an emission-only study has no counterpart for."""
    names = sorted({d.object.name for d in seen.shadow_catchers})
    return [f"{quoted(name)} is a shadow catcher: the study has no shadows to catch, so turn "
            "it off (Object Properties › Visibility › Shadow Catcher) or disable it in renders"
            for name in names]


def _mixes_materials(ob):
    """Whether ``ob`` shows a study material in some slots and something else in others (an
    object that shows none is not mixed: the headless entry is about to apply the study)."""
    study = [s.material is not None and s.material.phong_study.is_study
             for s in ob.material_slots]
    return any(study) and not all(study)


def object_refusal(ob):
    """Why the study cannot be applied to ``ob``, or None when it can."""
    if ob.type in CONVERTIBLE:
        return (f"{quoted(ob.name)} is a {CONVERTIBLE[ob.type]} object, not a mesh: convert it "
                "with Object › Convert › Mesh, then apply the study again")
    if ob.type != "MESH":
        return (f"{quoted(ob.name)} is {_a(ob.type.lower())} object, not a mesh: the study shades "
                "mesh faces only, so deselect it")
    linked = linked_library(ob) or linked_library(ob.data)
    if linked is not None:
        return (f"{quoted(ob.name)} is linked from library {quoted(linked)} and cannot be "
                "edited: make it local (Object › Relations › Make Local) and apply the study again")
    if len(ob.data.polygons) == 0:
        return (f"Mesh {quoted(ob.name)} has no faces, only vertices or edges: fill it with faces "
                "(Edit Mode › F), or leave it out (deselect it, or disable it in renders)")
    return None


def quoted(name):
    """A name in a message: quoted, with any control character (a newline, a tab) escaped, so
    the message stays one line that says exactly which object it means."""
    shown = "".join(c if c.isprintable() else repr(c)[1:-1] for c in name)
    return f"'{shown}'"


def _a(word):
    """``word`` with its indefinite article: "an area", "a spot"."""
    return f"{'an' if word[0] in 'aeiou' else 'a'} {word}"


def material_value_error(material):
    """Why ``material``'s study values cannot be rendered (NaN, negative, inf), or None."""
    s = material.phong_study
    for name in ("ambient", "diffuse", "specular"):
        values = tuple(getattr(s, name))
        if not all(math.isfinite(x) and x >= 0.0 for x in values):
            shown = ", ".join(f"{x:g}" for x in values)
            return (f"Material {quoted(material.name)} has {name} ({shown}): set each channel to a "
                    "finite value ≥ 0 in the Phong Study panel")
    if not (math.isfinite(s.exponent) and s.exponent >= 0.0):
        return (f"Material {quoted(material.name)} has exponent {s.exponent:g}: set a finite value "
                "≥ 0 in the Phong Study panel")
    return None


def drawn_non_mesh_error(seen):
    """Why a non-mesh object the render shows makes the study render wrong, or None.

    Empties, cameras and lights draw nothing. A curve, surface, text or metaball that evaluates
    to faces, hair curves, point clouds, volumes and grease pencil would appear in the render
    with the user's own material and be missing from the evaluator's scene.
    """
    for d in sorted(seen.others, key=lambda d: d.name):
        ob = d.object
        if ob.type in _DRAWN_NON_MESH:
            kind = _DRAWN_NON_MESH[ob.type]
        elif ob.type in CONVERTIBLE:
            if not seen.faces.get(ob.name):
                continue  # a bare path, an empty text: draws nothing
            kind = CONVERTIBLE[ob.type]
        else:
            continue
        return (f"{quoted(d.name)} is a {kind} object that renders, but the study shades meshes "
                "only: convert it with Object › Convert › Mesh and apply the study, or "
                "disable it in renders")
    return None
