"""Instances in the add-on's renders: for one study render each instance the render shows is an
object of its own, and afterwards the scene is exactly as it was.

The study's "Phong Study" modifier lights an object where the object stands (its Self Object
transform: docs/scenes.md, "Instances"), so an instance drawn elsewhere needs an object of its
own. ``blender-phong render`` makes the instances real in its throw-away copy of the file
(``headless.realize_instances``); in Blender the file is the user's, so :func:`made_real` does
the same for the length of one render and takes it back: a copy of the instanced object (its
mesh, modifiers and the study material in its slots are the original's, shared) at each
instance's own world matrix from the render depsgraph, the instancer's instancing turned off,
and on leaving the copies removed and every flag put back, whatever ended the block.

Apply Study on an instancer (:func:`instanced_meshes`) applies the study to the objects it
instances: the instances share their originals' materials, so the originals are what the study
is applied to, even where they sit in a collection the view layer excludes.
"""

from __future__ import annotations

import contextlib

import bpy

from . import livelinks, visibility

#: Instance types an object instances with by itself (as opposed to a modifier's instances).
_INSTANCING = ("COLLECTION", "VERTS", "FACES")

#: A copy's world matrix may differ from its instance's by this much (Blender decomposes it
#: into location, rotation and scale; a sheared instance matrix cannot be held that way).
MATRIX_TOLERANCE = 1e-5


class InstanceError(Exception):
    """An instance the add-on cannot render as the study; the message says what to do."""


def _quoted(name):
    from .preflight import quoted
    return quoted(name)


def scene_objects(scene):
    """The scene's objects and the ones its collection instances instance (which need not be
    in the scene themselves: a study applied to them is the scene's study too)."""
    found = set(scene.objects)
    found.update(inner for ob in scene.objects if ob.instance_type == "COLLECTION"
                 and ob.instance_collection is not None
                 for inner in ob.instance_collection.all_objects)
    return found


def may_instance(ob):
    """Whether ``ob`` can instance objects in a render (a cheap look at its settings; the
    study's own modifier instances nothing)."""
    from .builders.common import MODIFIER_NAME
    return ob.instance_type in _INSTANCING or any(
        m.type in ("NODES", "PARTICLE_SYSTEM") and m.name != MODIFIER_NAME
        for m in ob.modifiers)


def instanced_meshes(scene, objects):
    """(instancers, instanced): those of ``objects`` that instance objects in a render of
    ``scene``, and the original mesh objects they instance (a collection instance's meshes,
    the objects geometry nodes or particles instance), each in name order: the render
    depsgraph's answer (:func:`visibility.probe`) where Blender can render the scene, else the
    viewport's."""
    parents = {ob for ob in objects if may_instance(ob)}
    if not parents:
        return [], []

    def visit(depsgraph):
        found = {}
        for inst in depsgraph.object_instances:
            if not inst.is_instance or inst.parent is None:
                continue
            parent, original = inst.parent.original, inst.object.original
            if parent in parents and original != parent and inst.object.type == "MESH":
                found.setdefault(parent, set()).add(original)
        return found

    found = None
    if scene.camera is not None:
        try:
            found = visibility.probe(scene, visit)
        except RuntimeError:  # Blender cannot render the scene now ("Image too small")
            found = None
    if found is None:
        found = visit(bpy.context.evaluated_depsgraph_get())
    instanced = set().union(*found.values()) if found else set()
    return (sorted(found, key=lambda ob: ob.name), sorted(instanced, key=lambda ob: ob.name))


def by_modifier(ob):
    """Whether ``ob``'s instances come from geometry nodes (not its instance type, not
    particles): the study's own modifier after them would turn the instances of objects into
    instances of geometry, so the study is applied to what it instances, not to it."""
    return ob.instance_type not in _INSTANCING and not _particles(ob)


def has_instances(seen):
    """Whether a :class:`visibility.Shown` has drawn instances (those :func:`made_real`
    follows)."""
    return any(d.is_instance for d in seen.meshes + seen.others)


def _own_faces(ob):
    return len(ob.data.polygons) if ob.type == "MESH" else 0


def _plan(scene, engine):
    """(instances to copy, instancers, refusals) of a study render of ``scene``."""
    seen = visibility.probe(scene, lambda depsgraph: visibility.collect(
        depsgraph, scene, engine, read_mesh=_own_faces))
    drawn = [d for d in seen.meshes + seen.others if d.is_instance]
    parents = sorted({d.parent for d in drawn}, key=lambda ob: ob.name)
    own = {d.object: d.mesh for d in seen.meshes if not d.is_instance}
    # an instancer of lights as well: its lights would go with its instancing
    refusals = livelinks.instanced_light_errors(seen.lights)
    for parent in parents:
        mine = [d for d in drawn if d.parent == parent]
        if any(d.object == parent for d in mine):
            refusals.append(
                f"{_quoted(parent.name)} instances geometry of its own (geometry nodes), which "
                "has no object to light it from: instance an object instead (Object Info), or "
                "make the instances real (Object › Apply › Make Instances Real), or render "
                "with blender-phong render")
        elif parent.instance_type not in _INSTANCING and not _particles(parent) and \
                own.get(parent):
            refusals.append(
                f"{_quoted(parent.name)} draws faces of its own and geometry-nodes instances, "
                "which the study cannot separate: make the instances real (Object › Apply › "
                "Make Instances Real), or render with blender-phong render")
        for original in sorted({d.object for d in mine if d.object != parent and
                                not d.holdout}, key=lambda ob: ob.name):
            slots = [s.material for s in original.material_slots]
            if original.type == "MESH" and not (
                    slots and all(m is not None and m.phong_study.is_study for m in slots)):
                refusals.append(
                    f"Mesh {_quoted(original.name)}, instanced by {_quoted(parent.name)}, "
                    "shows no Phong Study material in every slot: select "
                    f"{_quoted(parent.name)} and click Apply Study")
    return drawn, parents, refusals


def _particles(ob):
    return [m for m in ob.modifiers if m.type == "PARTICLE_SYSTEM" and m.show_render]


class _Saved:
    """Attributes set for the block, and their values before, to put back in reverse."""

    def __init__(self):
        self.values = []

    def set(self, owner, name, value):
        self.values.append((owner, name, getattr(owner, name)))
        setattr(owner, name, value)

    def restore(self):
        for owner, name, value in reversed(self.values):
            setattr(owner, name, value)
        self.values.clear()


def _copy(d, scene, number):
    """An object of its own for instance ``d``: the original's copy (data, modifiers, material
    slots shared or copied as Blender copies an object), at the instance's world matrix."""
    from mathutils import Matrix

    original = d.object
    copy = original.copy()
    copy.name = f"{original.name} · {d.parent.name} #{number}"
    copy.parent = None
    copy.constraints.clear()
    copy.animation_data_clear()  # the matrix below is already the evaluated one
    copy.matrix_world = Matrix(d.matrix_world)
    copy.hide_render = False
    copy.visible_camera = True
    copy.is_holdout = d.holdout
    scene.collection.objects.link(copy)
    return copy


def _close(a, b):
    return all(abs(x - y) <= MATRIX_TOLERANCE * max(1.0, abs(y))
               for ra, rb in zip(a, b) for x, y in zip(ra, rb))


@contextlib.contextmanager
def made_real(scene, engine=None):
    """For the block, every instance a render of ``scene`` shows is an object of its own (its
    instancer's instancing off); yields the copies (empty where there are no instances). Raises
    :class:`InstanceError` before changing anything when an instance cannot be followed (geometry
    of its own, an instancer that also draws faces, an instanced mesh without the study)."""
    engine = (engine or scene.render.engine).upper()
    drawn, parents, refusals = _plan(scene, engine)
    if refusals:
        from .preflight import SHOWN_REFUSALS
        more = len(refusals) - SHOWN_REFUSALS
        raise InstanceError("; ".join(refusals[:SHOWN_REFUSALS])
                            + (f"; and {more} more" if more > 0 else ""))
    saved, copies = _Saved(), []
    try:
        counts = {}
        for d in drawn:
            counts[d.parent] = counts.get(d.parent, 0) + 1
            copies.append((_copy(d, scene, counts[d.parent]), d))
        for parent in parents:
            if parent.instance_type in _INSTANCING:
                if parent.instance_type != "COLLECTION":
                    # the children it instanced would render as themselves without it
                    for child in parent.children:
                        saved.set(child, "hide_render", True)
                saved.set(parent, "instance_type", "NONE")
                if not parent.show_instancer_for_render:
                    saved.set(parent, "hide_render", True)
            elif systems := _particles(parent):
                for m in systems:
                    saved.set(m, "show_render", False)
                if not parent.show_instancer_for_render:
                    saved.set(parent, "hide_render", True)
            else:  # geometry-nodes instances and no faces of its own (_plan): the copies stand in
                saved.set(parent, "hide_render", True)
        bpy.context.view_layer.update()
        for copy, d in copies:
            if not _close(copy.matrix_world, d.matrix_world):
                raise InstanceError(
                    f"The instance {_quoted(d.name)} has a sheared transform, which an object "
                    "of its own cannot hold: remove the shear (a non-uniform scale above a "
                    "rotation) or render with blender-phong render")
        yield [copy for copy, _ in copies]
    finally:
        for copy, _ in copies:
            bpy.data.objects.remove(copy, do_unlink=True)
        saved.restore()
