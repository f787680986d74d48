"""What a render shows: the objects, instances and lights that the view layer which renders
hands its render engine, taken from Blender itself.

Blender gives a render engine the depsgraph it evaluates for a *final render* of one view layer
(``depsgraph.mode == 'RENDER'``): excluded collections, collections and parents disabled for
renders, ``hide_render``, the view layer's own exclusions, modifiers' render settings, geometry
nodes with Is Viewport false, Simplify's render values — everything Blender decides before an
engine draws. Python cannot make such a depsgraph itself (``evaluated_depsgraph_get`` is the
viewport's), so :func:`probe` registers a render engine that draws nothing, makes it the scene's
engine for one ``bpy.ops.render.render(layer=...)`` and reads ``depsgraph.object_instances``
inside its ``render()``: the same list Cycles and EEVEE draw from, instances (collection,
geometry nodes, particles, instanced faces) included, each with its own world matrix.

What the engine then does with an object is read from the object, as Cycles reads it: its ray
visibility for the camera (``visible_camera``, the instancer's too), holdout (the object's own
flag or its collection's in this view layer: ``holdout_get``), indirect only
(``indirect_only_get``), shadow catcher. Those are the only rules here; none of Blender's
visibility rules is copied.

:func:`shown` is the one answer ("what does this render show?") that preflight, export, the
panels and the operators use; its ``lights`` are the lights the render has (for the light
helpers: a light in an excluded collection is not among them).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import bpy

#: The probe engine's id; registered only while :func:`probe` runs, so it never shows in the
#: Render Engine menu.
PROBE_ID = "PHONG_STUDY_PROBE"

#: Object types whose instances draw surfaces in a render.
DRAWN_TYPES = {"MESH", "CURVE", "SURFACE", "FONT", "META", "CURVES", "POINTCLOUD", "VOLUME",
               "GPENCIL", "GREASEPENCIL"}


@dataclass(frozen=True)
class Drawn:
    """One object instance of the render depsgraph.

    object : the original object (for an instance, the instanced one)
    parent : the original instancer, or None for an object drawn as itself
    matrix_world : 4 × 4 tuple of rows, where the render draws it (the instance's own)
    holdout : drawn as a holdout (a hole: colour and alpha 0)
    index : this instance's number among its parent's, 0 for an object drawn as itself
    mesh : what ``collect``'s ``read_mesh`` read from the evaluated (render) object, or None
    """

    object: object
    parent: object
    matrix_world: tuple
    holdout: bool = False
    index: int = 0
    mesh: object = field(default=None, compare=False)

    @property
    def is_instance(self):
        return self.parent is not None

    @property
    def name(self):
        """A name for messages and the scene file: the object's, or "Parent › Object #k"."""
        if self.parent is None:
            return self.object.name
        return f"{self.parent.name} › {self.object.name} #{self.index}"


@dataclass
class Shown:
    """What :func:`shown` found, each list in the depsgraph's order.

    view_layer : the name of the view layer that renders
    meshes : mesh instances the camera sees (holdouts included, flagged)
    others : other drawn types the camera sees (curves, text, volumes, ...): the caller decides
    lights : light objects the render has (hidden ones, excluded ones are not here)
    unseen : drawn instances the render has but camera rays do not reach (``visible_camera``
        off, indirect only): they are left out of the picture and of the scene file
    shadow_catchers : mesh instances marked as shadow catchers (also in ``meshes``)
    faces : object name → faces of its evaluated (render) geometry, for ``others``
    """

    view_layer: str
    meshes: list = field(default_factory=list)
    others: list = field(default_factory=list)
    lights: list = field(default_factory=list)
    unseen: list = field(default_factory=list)
    shadow_catchers: list = field(default_factory=list)
    faces: dict = field(default_factory=dict)

    def objects(self, instances=False):
        """The distinct original mesh objects drawn as themselves (``instances``: and the
        instanced ones), holdouts left out, in name order."""
        found = {d.object for d in self.meshes
                 if not d.holdout and (instances or not d.is_instance)}
        return sorted(found, key=lambda ob: ob.name)


def render_layer(scene):
    """The view layer a study render renders (alone: ``render_settings`` turns the others'
    Use for Rendering off for it, and records it): the one Blender's F12 renders where that is
    one layer (Render Single Layer on: the window's active layer; else the only layer with Use
    for Rendering on); where several would render, the active one (a picture of several layers
    is the compositor's, which the study turns off)."""
    active = bpy.context.view_layer if bpy.context.scene == scene else scene.view_layers[0]
    if scene.render.use_single_layer:
        return active
    used = [layer for layer in scene.view_layers if layer.use]
    if len(used) == 1:
        return used[0]
    return active if (active.use or not used) else used[0]


class _Probe(bpy.types.RenderEngine):
    bl_idname = PROBE_ID
    bl_label = "Phong Study probe"
    visit = None
    result = None
    error = None

    def render(self, depsgraph):
        cls = type(self)
        try:
            cls.result = cls.visit(depsgraph)
        except BaseException as exc:  # Blender would print it and go on: carry it out
            cls.error = exc


def probe(scene, visit, layer=None):
    """``visit(depsgraph)`` inside a final render of ``scene``'s view layer ``layer`` (default
    :func:`render_layer`); returns what it returned. Nothing is drawn and nothing is written.

    For the call, the scene's engine is the probe, compositing, the sequencer and Freestyle are
    off (a sequencer strip would replace the scene's render; Freestyle after a Python engine
    was measured to crash Blender 4.5) and ``layer`` is the one view layer used for rendering
    (``bpy.ops.render.render``'s ``layer`` is ignored outside the UI: it renders every used
    layer); all of it is put back as it was."""
    if _PROBING[0]:
        raise RuntimeError("a probe render cannot run inside another")
    layer = layer or render_layer(scene)
    r = scene.render
    saved = (r.engine, r.use_compositing, r.use_sequencer, r.use_freestyle)
    uses = [(vl, vl.use) for vl in scene.view_layers]
    bpy.utils.register_class(_Probe)
    _Probe.visit, _Probe.result, _Probe.error = visit, None, None
    _PROBING[0] = True
    try:
        r.engine, r.use_compositing, r.use_sequencer, r.use_freestyle = (PROBE_ID, False, False,
                                                                         False)
        for vl, _ in uses:
            vl.use = vl == layer
        bpy.ops.render.render(scene=scene.name)
        if _Probe.error is not None:
            raise _Probe.error
        return _Probe.result
    finally:
        r.engine, r.use_compositing, r.use_sequencer, r.use_freestyle = saved
        for vl, use in uses:
            vl.use = use
        _Probe.visit = _Probe.result = _Probe.error = None
        bpy.utils.unregister_class(_Probe)
        _PROBING[0] = False


#: True while :func:`probe` runs: the depsgraph updates its own settings cause are not the
#: user's (``livesync`` ignores them), and a probe cannot nest.
_PROBING = [False]


def probing():
    """Whether a probe render is running now."""
    return _PROBING[0]


def rendered_lights(scene):
    """The lights a final render of ``scene`` has (``Shown.lights``: :class:`Drawn`, instanced
    ones included), from the same probe as :func:`shown`. Which lights render does not depend
    on the camera or the border, but Blender renders nothing without a camera or with an
    empty border: for this call a scene without a camera has a temporary one and the border
    is off (both put back)."""
    r = scene.render
    saved = (scene.camera, r.use_border)
    made = None
    try:
        if scene.camera is None or scene.camera.type != "CAMERA":
            made = bpy.data.objects.new("Phong Study probe camera",
                                        bpy.data.cameras.new("Phong Study probe camera"))
            scene.collection.objects.link(made)
            scene.camera = made
        r.use_border = False
        return probe(scene, lambda depsgraph: collect(depsgraph, scene).lights)
    finally:
        scene.camera, r.use_border = saved
        if made is not None:
            data = made.data
            bpy.data.objects.remove(made, do_unlink=True)
            bpy.data.cameras.remove(data)


def _rows(matrix):
    return tuple(tuple(float(x) for x in row) for row in matrix)


def collect(depsgraph, scene, engine="CYCLES", read_mesh=None):
    """The :class:`Shown` of ``depsgraph`` (a render depsgraph, inside :func:`probe`) for a
    render with ``engine`` (Cycles alone honours indirect only).

    read_mesh : optional callable(evaluated object) → anything, called for every mesh instance
        the camera sees while the depsgraph holds it (a geometry-nodes instance's geometry
        exists only then); its result is the instance's ``Drawn.mesh``.
    """
    layer = scene.view_layers[depsgraph.view_layer.name]
    found = Shown(view_layer=layer.name)
    counts = {}
    for inst in depsgraph.object_instances:
        ob = inst.object
        original = ob.original
        parent = inst.parent.original if inst.is_instance and inst.parent is not None else None
        # A curve, text, surface or metaball draws its evaluated surface as an instance of a
        # mesh of its own: that is the object itself (not an instance), of its own type.
        itself = parent is not None and parent == original and original.type != "MESH"
        if itself:
            parent = None
        kind = original.type if itself else ob.type
        if kind != "LIGHT" and kind not in DRAWN_TYPES:
            continue
        base = parent if parent is not None else original
        index = 0
        if parent is not None:
            index = counts[parent.name, original.name] = counts.get(
                (parent.name, original.name), -1) + 1
        if kind == "LIGHT":
            found.lights.append(Drawn(original, parent, _rows(inst.matrix_world), False, index))
            continue
        camera = ob.visible_camera and (inst.parent is None or inst.parent.visible_camera)
        indirect = base.indirect_only_get(view_layer=layer)
        holdout = bool(ob.is_holdout or base.holdout_get(view_layer=layer))
        drawn = Drawn(original, parent, _rows(inst.matrix_world), holdout, index)
        if kind == "MESH" and camera and read_mesh is not None:
            drawn = Drawn(original, parent, drawn.matrix_world, holdout, index, read_mesh(ob))
        if not camera or (indirect and engine == "CYCLES"):
            found.unseen.append(drawn)
        elif kind == "MESH":
            found.meshes.append(drawn)
            if getattr(ob, "is_shadow_catcher", False):
                found.shadow_catchers.append(drawn)
        else:
            if not any(d.object == original and d.parent == parent for d in found.others):
                found.others.append(drawn)
            found.faces[original.name] = max(found.faces.get(original.name) or 0,
                                             _faces(ob))
    return found


def _faces(ob):
    """Faces of an evaluated object's surface (0 where it draws none or has no mesh form)."""
    if ob.type == "MESH":
        return len(ob.data.polygons)
    if ob.type not in ("CURVE", "SURFACE", "FONT", "META"):
        return 0
    mesh = ob.to_mesh()
    try:
        return 0 if mesh is None else len(mesh.polygons)
    finally:
        ob.to_mesh_clear()


def shown(scene, layer=None, engine=None):
    """What a final render of ``scene`` (its view layer ``layer``, default
    :func:`render_layer`) shows: a :class:`Shown`. Needs a camera (Blender renders nothing
    without one); preflight refuses a scene without one first. ``engine``: the engine the
    study renders with (default the scene's)."""
    engine = (engine or scene.render.engine).upper()
    found = probe(scene, lambda depsgraph: collect(depsgraph, scene, engine), layer)
    LAST[scene.name] = summary(found)
    return found


#: scene name → :func:`summary` of its last :func:`shown`: what the panels show (a panel
#: cannot render, so it shows the answer the last study call got).
LAST = {}


def summary(found):
    """One line for the panel: the view layer and what it shows."""
    meshes = found.objects()
    holdouts = {d.object.name for d in found.meshes if d.holdout}
    instances = sum(1 for d in found.meshes if d.is_instance)
    parts = [f"{len(meshes)} mesh object(s)"]
    if instances:
        parts.append(f"{instances} instance(s)")
    if holdouts:
        parts.append(f"{len(holdouts)} holdout(s)")
    if found.unseen:
        parts.append(f"{len(found.unseen)} unseen by the camera")
    return f"View layer '{found.view_layer}' renders " + ", ".join(parts)
