"""Apply the study material to objects and restore their own materials, non-destructively.

Apply touches only the object level of each material slot: it switches the slot's link to
OBJECT and puts the study material there, so a mesh shared by other objects and the user's
materials themselves are never edited. What the slot held (link, object-level and data-level
material) is remembered in ``object.phong_study.originals``; those pointers also keep the
originals alive (an ID pointer in a property group counts as a user), so a save and reload in
between loses nothing. Restore puts every slot back and removes what Apply added: study
materials nobody uses any more, the builders' "Phong Study" modifiers and their drivers.

Every check runs before the first change, so a refused call leaves the file as it was; the
operators turn ``StudyError`` into ``self.report({'ERROR'}, ...)`` and ``{'CANCELLED'}``.
"""

import hashlib
import math
import os

import bpy

from . import properties

#: Prefix of every modifier and generated data-block the builders name after the study.
STUDY_PREFIX = "Phong Study"

#: Object types Blender can turn into a mesh; refused with the menu path to convert them.
_CONVERTIBLE = {"CURVE": "curve", "SURFACE": "surface", "FONT": "text", "META": "metaball",
                "CURVES": "hair curves", "GPENCIL": "grease pencil",
                "GREASEPENCIL": "grease pencil"}


class StudyError(Exception):
    """Bad input. The message names the object (or scene, material, folder) and what to do."""


# --- checks -------------------------------------------------------------------------------------

def object_refusal(ob):
    """Why the study cannot be applied to ``ob``, or None when it can."""
    if ob.type in _CONVERTIBLE:
        return (f"'{ob.name}' is a {_CONVERTIBLE[ob.type]} object, not a mesh: convert it with "
                "Object › Convert › Mesh, then apply the study again")
    if ob.type != "MESH":
        kind = ob.type.lower()
        article = "an" if kind[0] in "aeiou" else "a"
        return (f"'{ob.name}' is {article} {kind} object, not a mesh: the study shades "
                "mesh faces only, so deselect it")
    linked = _linked_library(ob) or _linked_library(ob.data)
    if linked is not None:
        return (f"'{ob.name}' is linked from library '{linked}' and cannot be edited: make it "
                "local (Object › Relations › Make Local) and apply the study again")
    if len(ob.data.polygons) == 0:
        return (f"Mesh '{ob.name}' has no faces, only vertices or edges: fill it with faces "
                "(Edit Mode › F), or leave it out (deselect it, or disable it in renders)")
    return None


def _linked_library(id_block):
    """The library file path ``id_block`` is linked from (and not overridden), or None."""
    if id_block is None or id_block.library is None:
        return None
    return id_block.library.filepath


def check_objects(objects):
    """Raise StudyError naming every object the study cannot be applied to."""
    if not objects:
        raise StudyError("No object selected: select one or more mesh objects in the 3D "
                         "Viewport, then apply the study")
    refusals = [msg for ob in objects if (msg := object_refusal(ob)) is not None]
    if refusals:
        raise StudyError("; ".join(refusals))


def light_warnings(scene):
    """Warnings (not errors) about the scene's lights for Apply: the viewport still works."""
    from .livelinks import study_lights, unsupported_lights
    warnings = []
    if not study_lights(scene):
        warnings.append(f"Scene '{scene.name}' has no point, sun or spot light: the formula "
                        "sums over lights (ambient included), so the study renders black until "
                        "you add one")
    for ob in unsupported_lights(scene):
        warnings.append(f"Light '{ob.name}' is an {ob.data.type.lower()} light, which the study "
                        "ignores: change it to Point, Sun or Spot")
    return warnings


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


#: Object types that Cycles or EEVEE draw without being meshes; the evaluator would miss them.
_DRAWN_NON_MESH = {"CURVES": "hair curves", "POINTCLOUD": "point cloud", "VOLUME": "volume",
                   "GPENCIL": "grease pencil", "GREASEPENCIL": "grease pencil"}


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
        elif ob.type in _CONVERTIBLE:
            if depsgraph is None:
                depsgraph = bpy.context.evaluated_depsgraph_get()
            if _faces_drawn(ob, depsgraph) == 0:
                continue
            kind = _CONVERTIBLE[ob.type]
        else:
            continue
        return (f"'{ob.name}' is a {kind} object that renders, but the study shades meshes "
                "only: convert it with Object › Convert › Mesh and apply the study, or "
                "disable it in renders")
    return None


def check_scene(scene):
    """The checks a study render needs before any study material exists: an active camera, only
    supported lights, no drawn non-mesh object, and valid values in every study material already
    in the scene's slots. Raises StudyError; changes nothing.

    The headless render runs this before it applies the study, so a refusal there never runs a
    builder on bad values.
    """
    _check_camera_and_lights(scene)
    meshes = [ob for ob in scene.objects if ob.type == "MESH" and not ob.hide_render]
    for material in study_materials(meshes):
        if (msg := material_value_error(material)) is not None:
            raise StudyError(msg)
    check_drawn_objects(scene)


def check_drawn_objects(scene):
    """Raise StudyError when a non-mesh object would appear in the render (see
    :func:`drawn_non_mesh_error`). Separate from :func:`check_render` because it evaluates the
    depsgraph: the operators run it last, after the cheap checks and the output folder."""
    if (msg := drawn_non_mesh_error(scene)) is not None:
        raise StudyError(msg)


def _check_camera_and_lights(scene):
    from .livelinks import unsupported_lights
    if scene.camera is None:
        raise StudyError(f"Scene '{scene.name}' has no active camera: add a camera and make it "
                         "active (View › Cameras › Set Active Object as Camera)")
    bad_lights = unsupported_lights(scene)
    if bad_lights:
        names = ", ".join(f"'{ob.name}' ({ob.data.type.lower()})" for ob in bad_lights)
        raise StudyError(f"Unsupported light {names}: the formula knows point, sun and spot "
                         "lights only, so change its type or disable it in renders")


def check_render(scene, engine):
    """Raise StudyError for what makes a study render of ``scene`` impossible or wrong
    (besides :func:`check_drawn_objects`, which callers run as well).

    engine : 'CYCLES' or 'EEVEE'. Returns the list of warnings (e.g. no lights).
    """
    from .livelinks import study_lights
    _check_camera_and_lights(scene)
    objects = study_objects(scene)
    if not objects:
        raise StudyError(f"No object in scene '{scene.name}' shows a Phong Study material: "
                         "select mesh objects and click Apply Study first")
    for ob in scene.objects:
        if ob.type == "MESH" and not ob.hide_render and ob not in objects:
            raise StudyError(f"Mesh '{ob.name}' shows no Phong Study material, so the evaluator "
                             "cannot reproduce it: apply the study to it or disable it in "
                             "renders")
        if ob in objects and any(s.material is None or not s.material.phong_study.is_study
                                 for s in ob.material_slots):
            raise StudyError(f"Mesh '{ob.name}' mixes study and other materials: apply the "
                             "study to it again so every slot shows a study material")
    for material in study_materials(objects):
        if (msg := material_value_error(material)) is not None:
            raise StudyError(msg)
        if material.phong_study.backend == "OSL":
            if engine == "EEVEE":
                raise StudyError(f"Material '{material.name}' uses the OSL backend, which EEVEE "
                                 "cannot run: set its backend to Nodes or the engine to Cycles")
            if not bpy.app.build_options.cycles_osl:
                raise StudyError(f"Material '{material.name}' uses the OSL backend, but this "
                                 "Blender is built without OSL: set its backend to Nodes")
    warnings = []
    if not study_lights(scene):
        warnings.append(f"Scene '{scene.name}' has no point, sun or spot light: the render is "
                        "black (the formula sums over lights, ambient included)")
    return warnings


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


def _uses_nodes(material):
    # 5.x always shades with the node tree and deprecates reading use_nodes.
    return bpy.app.version >= (5, 0, 0) or material.use_nodes


# --- fingerprints -------------------------------------------------------------------------------

def _value_text(value):
    if hasattr(value, "__len__") and not isinstance(value, str):
        return "(" + ",".join(_value_text(v) for v in value) + ")"
    if isinstance(value, float):
        return f"{value:.9g}"
    if isinstance(value, bpy.types.ID):
        return f"<{value.name}>"
    return repr(value)


def material_fingerprint(material):
    """A short hash of what makes ``material`` look as it does (settings, nodes, links).

    Used to tell the user, on Restore, that an original was edited while the study was on.
    """
    if material is None:
        return ""
    parts = [material.name, _value_text(material.diffuse_color),
             _value_text(material.metallic), _value_text(material.roughness)]
    tree = material.node_tree if _uses_nodes(material) else None
    if tree is not None:
        for node in sorted(tree.nodes, key=lambda n: n.name):
            parts.append(f"{node.name}:{node.bl_idname}")
            for sock in node.inputs:
                if hasattr(sock, "default_value"):
                    parts.append(f"{sock.identifier}={_value_text(sock.default_value)}")
        for link in tree.links:
            parts.append(f"{link.from_node.name}.{link.from_socket.identifier}->"
                         f"{link.to_node.name}.{link.to_socket.identifier}")
    return hashlib.sha1("\n".join(parts).encode("utf8")).hexdigest()[:16]


# --- base colour --------------------------------------------------------------------------------

def base_colour(material):
    """k_d to start from: the Principled BSDF's Base Color feeding the material output, else the
    material's viewport colour, else the default grey. Linear RGB, 3 floats."""
    if material is None:
        return properties.DEFAULT_DIFFUSE
    tree = material.node_tree
    if tree is not None and _uses_nodes(material):
        for node in tree.nodes:
            if node.bl_idname == "ShaderNodeOutputMaterial" and node.is_active_output:
                surface = node.inputs["Surface"]
                if surface.is_linked:
                    source = surface.links[0].from_node
                    if source.bl_idname == "ShaderNodeBsdfPrincipled":
                        base = source.inputs["Base Color"]
                        if not base.is_linked:
                            return tuple(base.default_value[:3])
                break
    return tuple(material.diffuse_color[:3])


# --- apply --------------------------------------------------------------------------------------

def _object_level_material(ob, index):
    """The material stored on the object (not the mesh) for slot ``index``.

    Blender shows only the linked side through ``slot.material``, so flip the link to read the
    other side and flip it back: the slot ends exactly as it was.
    """
    slot = ob.material_slots[index]
    if slot.link == "OBJECT":
        return slot.material
    slot.link = "OBJECT"
    try:
        return slot.material
    finally:
        slot.link = "DATA"


def _new_material(name):
    material = bpy.data.materials.new(name)
    # 4.5 creates materials without a node tree; 5.x always has one and deprecates use_nodes.
    if material.node_tree is None:
        material.use_nodes = True
    return material


def study_material_for(original):
    """The study material standing in for ``original`` (None: an empty slot), made on demand.

    One study material per original, shared by every object that used it, named after it.
    """
    for material in bpy.data.materials:
        s = material.phong_study
        if s.is_study and material.library is None and s.source == original:
            if original is not None or material.name.startswith(STUDY_PREFIX):
                return material
    name = f"{original.name} · {STUDY_PREFIX}" if original is not None else STUDY_PREFIX
    material = _new_material(name)
    s = material.phong_study
    # Values first, is_study last: the update callbacks rebuild only study materials, and the
    # caller builds once, per object, after everything is assigned.
    s.diffuse = base_colour(original)
    s.source = original
    s.is_study = True
    return material


def _builder():
    try:
        from .builders import build_study
    except ImportError as exc:
        raise StudyError("The Phong Study material builders are missing from this "
                         "installation (phong_study.builders.build_study): reinstall the "
                         f"extension ({exc})") from exc
    return build_study


def _remember(ob):
    st = ob.phong_study
    st.originals.clear()
    st.modifier_names = "\n".join(m.name for m in ob.modifiers)
    st.had_animation_data = ob.animation_data is not None
    st.added_slots = 0
    if len(ob.material_slots) == 0:
        # No slot to put the study in: add one to the mesh; Restore removes it again.
        ob.data.materials.append(None)
        st.added_slots = 1
    for i, slot in enumerate(ob.material_slots):
        rec = st.originals.add()
        rec.slot_index = i
        rec.link = slot.link
        rec.data_material = ob.data.materials[i]
        rec.object_material = _object_level_material(ob, i)
        rec.data_material_name = rec.data_material.name if rec.data_material else ""
        rec.object_material_name = rec.object_material.name if rec.object_material else ""
        rec.fingerprint = material_fingerprint(slot.material)


def _assign(ob):
    """Put a study material into every slot of ``ob`` (object level). Returns them."""
    assigned = []
    for rec in ob.phong_study.originals:
        slot = ob.material_slots[rec.slot_index]
        original = slot.material
        study = study_material_for(original)
        slot.link = "OBJECT"
        slot.material = study
        rec.study_material = study
        assigned.append(study)
    ob.phong_study.applied = True
    return assigned


def apply_study(objects, scene):
    """Apply the study to ``objects`` (mesh objects) and build their materials.

    Idempotent: objects that already show the study are only rebuilt. Returns the messages to
    show (warnings about lights, what was applied). Raises StudyError before any change.
    """
    objects = list(objects)
    check_objects(objects)
    build_study = _builder()
    messages = [("WARNING", w) for w in light_warnings(scene)]
    done = []
    try:
        pairs = []
        for ob in objects:
            if ob.phong_study.applied:
                pairs += [(ob, m) for m in study_materials([ob])]
                continue
            _remember(ob)
            done.append(ob)
            pairs += [(ob, m) for m in dict.fromkeys(_assign(ob))]
        for ob, material in pairs:
            build_study(ob, material, scene)
    except Exception:
        # A builder failed half-way: undo this call's changes, then let the caller report it.
        for ob in done:
            _restore_object(ob, [])
        _purge_unused()
        raise
    fresh = len(done)
    again = len(objects) - fresh
    text = f"Applied the Phong Study to {fresh} object(s)"
    if again:
        text += f"; {again} already had it and were rebuilt"
    messages.append(("INFO", text))
    return messages


# --- restore ------------------------------------------------------------------------------------

def _restore_slot(ob, rec, notes):
    i = rec.slot_index
    if i >= len(ob.material_slots):
        notes.append(("WARNING", f"'{ob.name}' slot {i + 1} was removed after Apply; nothing to "
                                 "put back there"))
        return
    slot = ob.material_slots[i]
    study = rec.study_material
    if slot.link != "OBJECT" or slot.material != study:
        shown = slot.material.name if slot.material else "nothing"
        notes.append(("WARNING", f"'{ob.name}' slot {i + 1} now holds {shown!r}, assigned after "
                                 "Apply: kept it"))
        return
    # The material the slot showed before Apply, and whether it still exists.
    was_name = rec.object_material_name if rec.link == "OBJECT" else rec.data_material_name
    now = rec.object_material if rec.link == "OBJECT" else ob.data.materials[i]
    if was_name and now is None:
        notes.append(("WARNING", f"'{ob.name}' slot {i + 1}: its material '{was_name}' was "
                                 f"deleted after Apply, so the study material "
                                 f"'{study.name}' stays there"))
        return
    slot.material = rec.object_material
    slot.link = rec.link
    if now is not None and material_fingerprint(now) != rec.fingerprint:
        notes.append(("INFO", f"'{ob.name}' slot {i + 1}: '{now.name}' was edited after Apply; "
                              "restored it with your edits"))


def _restore_object(ob, notes):
    st = ob.phong_study
    for rec in st.originals:
        _restore_slot(ob, rec, notes)
    keep = set(st.modifier_names.split("\n")) if st.modifier_names else set()
    for mod in list(ob.modifiers):
        if mod.name.startswith(STUDY_PREFIX) and mod.name not in keep:
            _remove_modifier_drivers(ob, mod.name)
            ob.modifiers.remove(mod)
    if st.added_slots and len(ob.material_slots) > 0:
        last = len(ob.material_slots) - 1
        if ob.data.materials[last] is None and ob.material_slots[last].link == "DATA":
            _remove_last_slot(ob)
    anim = ob.animation_data
    if (not st.had_animation_data and anim is not None and anim.action is None
            and len(anim.drivers) == 0 and len(anim.nla_tracks) == 0):
        ob.animation_data_clear()
    st.originals.clear()
    st.applied = False
    st.modifier_names = ""
    st.added_slots = 0
    st.had_animation_data = False


def _remove_last_slot(ob):
    # mesh.materials.pop() leaves the object's own slot count stale; the operator syncs both.
    ob.active_material_index = len(ob.material_slots) - 1
    with bpy.context.temp_override(object=ob, active_object=ob):
        bpy.ops.object.material_slot_remove()


def _remove_modifier_drivers(ob, modifier_name):
    anim = ob.animation_data
    if anim is None:
        return
    prefix = f'modifiers["{modifier_name}"]'
    for fcurve in list(anim.drivers):
        if fcurve.data_path.startswith(prefix):
            anim.drivers.remove(fcurve)


def _purge_unused():
    """Remove study materials and generated node groups that nothing uses any more."""
    removed = 0
    for material in list(bpy.data.materials):
        if material.phong_study.is_study and material.users == 0 and material.library is None:
            bpy.data.materials.remove(material)
            removed += 1
    # Groups the builders made are named after the study; drop those left without a user.
    for _ in range(4):  # nested groups free their children one level per pass
        orphans = [g for g in bpy.data.node_groups
                   if g.users == 0 and g.library is None and g.name.startswith(STUDY_PREFIX)]
        if not orphans:
            break
        for group in orphans:
            bpy.data.node_groups.remove(group)
    return removed


def restore_study(objects):
    """Put back the original materials of ``objects`` and remove what Apply added.

    Returns the messages to show. Raises StudyError when none of them has the study applied.
    """
    objects = [ob for ob in objects if ob.type == "MESH"]
    applied = [ob for ob in objects if ob.phong_study.applied]
    if not applied:
        if not objects:
            raise StudyError("No mesh object selected: select the objects whose materials you "
                             "want back, then click Restore")
        names = ", ".join(f"'{ob.name}'" for ob in objects)
        raise StudyError(f"{names}: the Phong Study is not applied, so there is nothing to "
                         "restore")
    for ob in applied:
        if (lib := _linked_library(ob) or _linked_library(ob.data)) is not None:
            raise StudyError(f"'{ob.name}' is linked from library '{lib}' and cannot be "
                             "edited: make it local first")
    notes = []
    for ob in applied:
        _restore_object(ob, notes)
    _purge_unused()
    notes.append(("INFO", f"Restored the original materials of {len(applied)} object(s)"))
    return notes
