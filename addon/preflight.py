"""Everything a study refuses or warns about, decided before anything changes.

``preflight(scene, objects, engine)`` is the one check. Apply (``study.apply_study``), the render
operators, the headless entry and the classroom demos call it with what they are about to do;
it returns a :class:`Preflight` with the refusals (each names the object, light, material or
setting and says what to do) and the warnings (the work goes ahead). It reads Blender data and
never changes it, so a refused call leaves the file as it was; ``Preflight.check()`` raises
:class:`StudyError`, which the operators turn into ``self.report({'ERROR'}, ...)`` and
``{'CANCELLED'}`` and the headless entry into one stderr line and exit status 2.
"""

import math
import os
from dataclasses import dataclass, field

import bpy

from blender_phong import variants

from . import environment
from .livelinks import study_lights, unsupported_lights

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


def study_objects(scene):
    """The scene's visible mesh objects that show a study material, in name order."""
    return sorted(
        (ob for ob in scene.objects
         if ob.type == "MESH" and not ob.hide_render
         and any(s.material is not None and s.material.phong_study.is_study
                 for s in ob.material_slots)),
        key=lambda ob: ob.name)


def rendered_meshes(scene):
    """The scene's mesh objects visible in renders, in name order: what a study render shows,
    and what the headless entry applies the study to."""
    return sorted((ob for ob in scene.objects if ob.type == "MESH" and not ob.hide_render),
                  key=lambda ob: ob.name)


def linked_library(id_block):
    """The library file path ``id_block`` is linked from (and not overridden), or None."""
    if id_block is None or id_block.library is None:
        return None
    return id_block.library.filepath


def output_folder(scene):
    """The study's output folder as an absolute path, created and checked writable.

    Raises StudyError when it is relative to an unsaved file or cannot be written.
    """
    raw = scene.phong_study.output_dir
    if not raw:
        raise StudyError("The Phong Study output folder is empty: choose a folder in the "
                         "Phong panel (Output Folder)")
    if raw.startswith("//") and not bpy.data.filepath:
        raise StudyError(f"The output folder '{raw}' is relative to the .blend file, which is "
                         "not saved yet: save the file or choose an absolute folder")
    path = os.path.normpath(bpy.path.abspath(raw))
    try:
        os.makedirs(path, exist_ok=True)
        probe = os.path.join(path, ".phong_study_write_test")
        with open(probe, "w") as fh:
            fh.write("ok")
        os.remove(probe)
    except OSError as exc:
        raise StudyError(f"The output folder '{path}' is not writable ({exc.strerror}): choose "
                         "another folder in the Phong panel (Output Folder)") from exc
    return path


# --- the one check ----------------------------------------------------------------------------

def preflight(scene, objects, engine, backend=None):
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
    Returns a :class:`Preflight`.
    """
    found = Preflight()
    objects = list(objects)
    if engine is None:
        _apply_checks(scene, objects, found)
    else:
        _render_checks(scene, objects, engine.upper(), backend, found)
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
        found.warnings.append(f"Scene '{scene.name}' has no point or sun light: the formula "
                              "sums over lights (ambient included), so the study renders black "
                              "until you add one")
    for ob in unsupported_lights(scene):
        found.warnings.append(f"Light '{ob.name}' is {_a(ob.data.type.lower())} light, which "
                              "the study ignores: change it to Point or Sun")


def _render_checks(scene, objects, engine, backend, found):
    refuse = found.refusals.append
    if scene.camera is None:
        refuse(f"Scene '{scene.name}' has no active camera: add a camera and make it active "
               "(View › Cameras › Set Active Object as Camera)")
    bad_lights = unsupported_lights(scene)
    if bad_lights:
        names = ", ".join(f"'{ob.name}' ({ob.data.type.lower()})" for ob in bad_lights)
        refuse(f"Unsupported light {names}: the study lights with point and sun lights only, "
               "so change its type or disable it in renders")
    meshes = rendered_meshes(scene)
    if not meshes:
        refuse(f"Scene '{scene.name}' has no mesh object visible in renders: add one, or "
               "enable one in renders")
    elif not objects:
        refuse(f"No object in scene '{scene.name}' shows a Phong Study material: select mesh "
               "objects and click Apply Study first")
    found.refusals += [msg for ob in objects if (msg := object_refusal(ob)) is not None]
    covered = set(objects)
    for ob in meshes:
        if ob not in covered:
            refuse(f"Mesh '{ob.name}' shows no Phong Study material, so the evaluator cannot "
                   "reproduce it: apply the study to it or disable it in renders")
        elif _mixes_materials(ob):
            refuse(f"Mesh '{ob.name}' mixes study and other materials: apply the study to it "
                   "again so every slot shows a study material")
    if (msg := drawn_non_mesh_error(scene)) is not None:
        refuse(msg)
    for material in study_materials(objects):
        if (backend or material.phong_study.backend) == "OSL":
            if not variants.renders_in("osl", engine):
                refuse(f"Material '{material.name}' uses the OSL backend, which EEVEE cannot "
                       "run: set its backend to Nodes or the engine to Cycles")
            elif (why := environment.osl_unavailable_reason()) is not None:
                refuse(f"Material '{material.name}' uses the OSL backend, but {why}: set its "
                       "backend to Nodes")
    if not study_lights(scene):
        found.warnings.append(f"Scene '{scene.name}' has no point or sun light: the render is "
                              "black (the formula sums over lights, ambient included)")


def _mixes_materials(ob):
    """Whether ``ob`` shows a study material in some slots and something else in others (an
    object that shows none is not mixed: the headless entry is about to apply the study)."""
    study = [s.material is not None and s.material.phong_study.is_study
             for s in ob.material_slots]
    return any(study) and not all(study)


def object_refusal(ob):
    """Why the study cannot be applied to ``ob``, or None when it can."""
    if ob.type in CONVERTIBLE:
        return (f"'{ob.name}' is a {CONVERTIBLE[ob.type]} object, not a mesh: convert it with "
                "Object › Convert › Mesh, then apply the study again")
    if ob.type != "MESH":
        return (f"'{ob.name}' is {_a(ob.type.lower())} object, not a mesh: the study shades "
                "mesh faces only, so deselect it")
    linked = linked_library(ob) or linked_library(ob.data)
    if linked is not None:
        return (f"'{ob.name}' is linked from library '{linked}' and cannot be edited: make it "
                "local (Object › Relations › Make Local) and apply the study again")
    if len(ob.data.polygons) == 0:
        return (f"Mesh '{ob.name}' has no faces, only vertices or edges: fill it with faces "
                "(Edit Mode › F), or leave it out (deselect it, or disable it in renders)")
    return None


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
            return (f"Material '{material.name}' has {name} ({shown}): set each channel to a "
                    "finite value ≥ 0 in the Phong Study panel")
    if not (math.isfinite(s.exponent) and s.exponent >= 0.0):
        return (f"Material '{material.name}' has exponent {s.exponent:g}: set a finite value "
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
        if ob.hide_render:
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
        return (f"'{ob.name}' is a {kind} object that renders, but the study shades meshes "
                "only: convert it with Object › Convert › Mesh and apply the study, or "
                "disable it in renders")
    return None
