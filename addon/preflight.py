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

from . import environment
from .livelinks import (
    instanced_light_errors,
    light_linking_error,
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
    """Whether ``ob`` is visible in renders: its own flag and every collection it is in."""
    return not ob.hide_render and not any(c.hide_render for c in ob.users_collection)


def study_objects(scene):
    """The scene's mesh objects visible in renders that show a study material, in name order."""
    return [ob for ob in rendered_meshes(scene)
            if any(s.material is not None and s.material.phong_study.is_study
                   for s in ob.material_slots)]


def rendered_meshes(scene):
    """The scene's mesh objects visible in renders, in name order: what a study render shows,
    and what the headless entry applies the study to."""
    return sorted((ob for ob in scene.objects if ob.type == "MESH" and renders(ob)),
                  key=lambda ob: ob.name)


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

def preflight(scene, objects, engine, backend=None, samples=None, verify=False):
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
    Returns a :class:`Preflight`.
    """
    found = Preflight()
    objects = list(objects)
    if engine is None:
        _apply_checks(scene, objects, found)
    else:
        engine = engine.upper()
        _camera_checks(scene, found)
        _light_checks(scene, found)
        _object_checks(scene, objects, engine, backend, found)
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
    found.refusals += instanced_light_errors(scene, bpy.context.evaluated_depsgraph_get())
    if not study_lights(scene):
        found.warnings.append(f"Scene {quoted(scene.name)} has no point or sun light: the render "
                              "is black (the formula sums over lights, ambient included)")


def _object_checks(scene, objects, engine, backend, found):
    refuse = found.refusals.append
    meshes = rendered_meshes(scene)
    if not meshes:
        refuse(f"Scene {quoted(scene.name)} has no mesh object visible in renders: add one, or "
               "enable one in renders")
    elif not objects:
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
    if (msg := drawn_non_mesh_error(scene)) is not None:
        refuse(msg)
    found.refusals += instance_errors(scene)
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
    """Why mesh ``ob``'s geometry cannot be studied (a zero scale, a vertex at NaN or inf, a
    modifier that renders differently from the viewport), or None."""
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
    for mod in ob.modifiers:
        if mod.show_render != mod.show_viewport:
            return (f"Mesh {quoted(ob.name)}: modifier {quoted(mod.name)} is enabled differently "
                    "for viewport and render; enable or disable it for both so the evaluator sees "
                    "the render's triangles")
        levels = getattr(mod, "levels", None)
        render_levels = getattr(mod, "render_levels", None)
        if levels is not None and render_levels is not None and levels != render_levels:
            return (f"Mesh {quoted(ob.name)}: modifier {quoted(mod.name)} has {levels} viewport "
                    f"and {render_levels} render levels; set them equal so the evaluator sees the "
                    "render's triangles")
    return None


#: Object types whose instances draw something (instanced lights, cameras and empties do not
#: change an emission-only study render).
_DRAWN_TYPES = {"MESH", "CURVE", "SURFACE", "FONT", "META", "CURVES", "POINTCLOUD", "VOLUME",
                "GPENCIL", "GREASEPENCIL"}


def instance_errors(scene, most=SHOWN_REFUSALS):
    """One refusal per object visible in renders that instances drawn geometry (a collection
    instance, particles, instanced vertices or faces, geometry-nodes instances): the instances
    render with their own materials and are missing from the evaluator's scene."""
    depsgraph = bpy.context.evaluated_depsgraph_get()
    found = {}
    for inst in depsgraph.object_instances:
        if not inst.is_instance or inst.object.type not in _DRAWN_TYPES:
            continue
        parent = inst.parent.original if inst.parent is not None else None
        if parent is None or not renders(parent) or parent.name in found:
            continue
        what = (f"collection {quoted(parent.instance_collection.name)}"
                if parent.instance_type == "COLLECTION" and parent.instance_collection
                else f"{_a(inst.object.type.lower())} ({quoted(inst.object.original.name)})")
        found[parent.name] = (f"{quoted(parent.name)} instances {what} in renders, which the study "
                              "cannot reproduce: make the instances real (Object › Apply › Make "
                              f"Instances Real) and apply the study to them, or disable "
                              f"{quoted(parent.name)} in renders")
        if len(found) >= most:
            break
    return [found[name] for name in sorted(found)]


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


def _faces_drawn(ob, depsgraph):
    """How many faces ``ob`` (a curve, surface, text or metaball) renders as, through its
    evaluated mesh: a bare path or an empty text draws nothing and may stay."""
    evaluated = ob.evaluated_get(depsgraph)
    mesh = evaluated.to_mesh()
    try:
        return 0 if mesh is None else len(mesh.polygons)
    finally:
        evaluated.to_mesh_clear()


def drawn_non_mesh_error(scene):
    """Why a non-mesh object visible in renders makes the study render wrong, or None.

    Empties, cameras and lights draw nothing. A curve, surface, text or metaball that evaluates
    to faces, hair curves, point clouds, volumes and grease pencil would appear in the render
    with the user's own material and be missing from the evaluator's scene.
    """
    depsgraph = None
    for ob in sorted(scene.objects, key=lambda o: o.name):
        if not renders(ob):
            continue
        if ob.type in _DRAWN_NON_MESH:
            kind = _DRAWN_NON_MESH[ob.type]
        elif ob.type in CONVERTIBLE:
            if depsgraph is None:
                depsgraph = bpy.context.evaluated_depsgraph_get()
            if _faces_drawn(ob, depsgraph) == 0:
                continue
            kind = CONVERTIBLE[ob.type]
        else:
            continue
        return (f"{quoted(ob.name)} is a {kind} object that renders, but the study shades meshes "
                "only: convert it with Object › Convert › Mesh and apply the study, or "
                "disable it in renders")
    return None
