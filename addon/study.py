"""Apply the study material to objects and restore their own materials, non-destructively.

Apply touches only the object level of each material slot: it switches the slot's link to
OBJECT and puts the study material there, so a mesh shared by other objects and the user's
materials themselves are never edited. What the slot held (link, object-level and data-level
material) is remembered in ``object.phong_study.originals``; those pointers also keep the
originals alive (an ID pointer in a property group counts as a user), so a save and reload in
between loses nothing. Restore puts every slot back and removes what Apply added: study
materials nobody uses any more, the builders' "Phong Study" modifiers and their drivers.

Apply runs :func:`preflight.preflight` before its first change, so a refused call leaves the
file as it was; the operators turn ``StudyError`` into ``self.report({'ERROR'}, ...)`` and
``{'CANCELLED'}``.
"""

import hashlib

import bpy

from . import properties
from .builders import build_study
from .preflight import StudyError, linked_library, preflight, quoted, study_materials

#: Prefix of every modifier and generated data-block the builders name after the study.
STUDY_PREFIX = "Phong Study"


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


def apply_study(objects, scene, settings=None):
    """Apply the study to ``objects`` (mesh objects) and build each of their materials once.

    settings : optional {``material.phong_study`` attribute: value} (e.g. ``shading_mode``,
        ``backend``) given to every study material of ``objects`` before it is built.
    Idempotent: objects that already show the study are only rebuilt. Returns the messages to
    show (warnings about lights, what was applied). Raises StudyError (the refusals of
    :func:`preflight.preflight`) before any change.
    """
    objects = list(objects)
    messages = [("WARNING", w) for w in preflight(scene, objects, None).check()]
    done, before = [], {}
    try:
        pairs = []
        for ob in objects:
            if ob.phong_study.applied:
                pairs += [(ob, m) for m in study_materials([ob])]
                continue
            _remember(ob)
            done.append(ob)
            pairs += [(ob, m) for m in dict.fromkeys(_assign(ob))]
        with properties.deferred_rebuilds():
            for material in dict.fromkeys(m for _, m in pairs):
                s = material.phong_study
                before[material] = {key: getattr(s, key) for key in settings or {}}
                for key, value in (settings or {}).items():
                    setattr(s, key, value)
        for ob, material in pairs:
            build_study(ob, material, scene)
    except Exception:
        # A builder failed half-way: undo this call's changes, then let the caller report it.
        with properties.deferred_rebuilds():
            for material, values in before.items():
                for key, value in values.items():
                    setattr(material.phong_study, key, value)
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
    from . import view_settings
    if (note := view_settings.apply(scene)) is not None:
        messages.append(("INFO", note))
    return messages


# --- restore ------------------------------------------------------------------------------------

def _restore_slot(ob, rec, notes):
    i = rec.slot_index
    if i >= len(ob.material_slots):
        notes.append(("WARNING", f"{quoted(ob.name)} slot {i + 1} was removed after Apply; "
                                 "nothing to put back there"))
        return
    slot = ob.material_slots[i]
    study = rec.study_material
    if slot.link != "OBJECT" or slot.material != study:
        shown = slot.material.name if slot.material else "nothing"
        notes.append(("WARNING", f"{quoted(ob.name)} slot {i + 1} now holds {shown!r}, assigned "
                                 "after Apply: kept it"))
        return
    # The material the slot showed before Apply, and whether it still exists.
    was_name = rec.object_material_name if rec.link == "OBJECT" else rec.data_material_name
    now = rec.object_material if rec.link == "OBJECT" else ob.data.materials[i]
    if was_name and now is None:
        notes.append(("WARNING", f"{quoted(ob.name)} slot {i + 1}: its material "
                                 f"{quoted(was_name)} was "
                                 f"deleted after Apply, so the study material "
                                 f"{quoted(study.name)} stays there"))
        return
    slot.material = rec.object_material
    slot.link = rec.link
    if now is not None and material_fingerprint(now) != rec.fingerprint:
        notes.append(("INFO", f"{quoted(ob.name)} slot {i + 1}: {quoted(now.name)} was edited "
                              "after Apply; restored it with your edits"))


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
    # The OSL backend's shader texts, once no study material of that name is left.
    from .builders.osl_builder import TEXT_PREFIX
    for text in list(bpy.data.texts):
        if text.name.startswith(TEXT_PREFIX) and text.library is None:
            material = bpy.data.materials.get(text.name[len(TEXT_PREFIX):])
            if material is None or not material.phong_study.is_study:
                bpy.data.texts.remove(text)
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
        names = ", ".join(f"{quoted(ob.name)}" for ob in objects)
        raise StudyError(f"{names}: the Phong Study is not applied, so there is nothing to "
                         "restore")
    for ob in applied:
        if (lib := linked_library(ob) or linked_library(ob.data)) is not None:
            raise StudyError(f"{quoted(ob.name)} is linked from library {quoted(lib)} and cannot "
                             "be edited: make it local first")
    notes = []
    for ob in applied:
        _restore_object(ob, notes)
    _purge_unused()
    from . import view_settings
    for scene in bpy.data.scenes:
        if not any(ob.phong_study.applied for ob in scene.objects):
            if (note := view_settings.restore(scene)) is not None:
                notes.append(("INFO", note))
    notes.append(("INFO", f"Restored the original materials of {len(applied)} object(s)"))
    return notes
