"""The probe: point at a study object in the 3D Viewport and see the formula there.

``PHONG_OT_probe`` (the Phong tab's Probe sub-panel, or Shift+Alt+P over the viewport) is a modal
operator. On every pointer move it casts the ray under the pointer into the evaluated scene,
finds the study object's loop triangle (the triangulation ``export.py`` writes) and the point's
barycentrics, and asks ``blender_phong.probe`` for the formula there in all three modes;
``probe_draw`` draws it beside the pointer. A click pins the probe (another click releases it);
Esc or a right-click ends it.

It changes nothing in the file (no undo step): the exported scene is cached in this module and
rebuilt only after a depsgraph update, never per pointer move; the last probe is kept as JSON in
``WindowManager.phong_probe``, a runtime property (window-manager properties are not saved), so
a test can read what the probe showed.
"""

import json

import bpy
from bpy.props import StringProperty
from bpy.types import Operator, Panel


class _State:
    """The probe's runtime state (one probe at a time, like Blender's own modal tools)."""

    prepared = None       # blender_phong.probe.Prepared of the scene as last exported
    polygons = None       # {object name: (m,) polygon index of each loop triangle}
    dirty = True          # a depsgraph update since the export
    exports = 0           # how many times the scene was exported (the cache's test)
    result = None         # the last probe (dict), drawn by probe_draw
    view = None           # what probe_draw needs of the view: pointer, area, arrow length
    pinned = False
    running = False


STATE = _State()


def _on_depsgraph_update(scene, depsgraph):
    # Only data changes matter; the probe's own window-manager property is not one.
    if any(not isinstance(u.id, bpy.types.WindowManager) for u in depsgraph.updates):
        STATE.dirty = True


def _polygons_of(ob, depsgraph):
    """(m,) the evaluated mesh's polygon index of each loop triangle, in export.py's order."""
    import numpy as np
    ob_eval = ob.evaluated_get(depsgraph)
    mesh = ob_eval.to_mesh()
    try:
        mesh.calc_loop_triangles()
        out = np.empty(len(mesh.loop_triangles), dtype=np.int32)
        mesh.loop_triangles.foreach_get("polygon_index", out)
    finally:
        ob_eval.to_mesh_clear()
    return out


def prepared_scene(context):
    """The exported study scene ready for probing, rebuilt only when the depsgraph changed.
    Raises export.ExportError (its message names the object and what to do)."""
    if STATE.dirty or STATE.prepared is None:
        from blender_phong import probe as core

        from .export import scene_for_evaluator
        depsgraph = context.evaluated_depsgraph_get()
        scene = scene_for_evaluator(depsgraph, context.scene, study_only=True)
        STATE.prepared = core.prepare(scene)
        STATE.polygons = {ob.name: _polygons_of(context.scene.objects[ob.name], depsgraph)
                          for ob in scene.objects}
        STATE.dirty = False
        STATE.exports += 1
    return STATE.prepared


def probe_ray(context, origin, direction):
    """The formula where the ray from ``origin`` along ``direction`` (world space) meets the
    scene: ``blender_phong.probe.at_point``'s dict, plus ``pixel_centre`` (each mode's value at
    the centre of the render pixel the point lies in, on the same triangle: what the evaluator
    computes for that pixel) and ``polygon`` (Blender's face index). None when the ray hits
    nothing; {"miss": reason} when it hits an object that is not in the study."""
    import numpy as np

    from blender_phong import probe as core
    depsgraph = context.evaluated_depsgraph_get()
    hit, location, _normal, index, ob, _matrix = context.scene.ray_cast(
        depsgraph, tuple(origin), tuple(direction))
    if not hit:
        return None
    prepared = prepared_scene(context)
    name = ob.original.name if ob.original is not None else ob.name
    if name not in prepared.names:
        return {"miss": f"'{name}' is not in the study (no study material, or hidden from "
                        "renders)"}
    candidates = np.flatnonzero(STATE.polygons[name] == index)
    triangle, bary = core.locate(prepared, name, np.array(location), candidates)
    result = core.at_point(prepared, name, triangle, bary=bary)
    result["polygon"] = int(index)
    px = result["pixel"]
    if px is not None:
        centre = core.at_pixel(prepared, px["x"], px["y"], name, triangle)
        result["pixel_centre"] = {m: centre["modes"][m]["value"] for m in core.MODES}
    return result


def _view_region(area, event):
    """The viewport's main region under the pointer (None elsewhere: sidebar, header...)."""
    for region in area.regions:
        if region.type == "WINDOW" and region.x <= event.mouse_x < region.x + region.width \
                and region.y <= event.mouse_y < region.y + region.height:
            return region
    return None


def probe_at(context, area, region, x, y):
    """Probe at region coordinates (x, y) of a 3D Viewport's main region; stores and returns
    the result (also as JSON in ``window_manager.phong_probe``)."""
    from bpy_extras import view3d_utils
    rv3d = region.data
    origin = view3d_utils.region_2d_to_origin_3d(region, rv3d, (x, y))
    direction = view3d_utils.region_2d_to_vector_3d(region, rv3d, (x, y))
    result = probe_ray(context, origin, direction)
    eye = rv3d.view_matrix.inverted().translation
    STATE.view = {"area": area.as_pointer(), "region": region.as_pointer(),
                  "pointer": (x, y), "eye": tuple(eye), "ortho": not rv3d.is_perspective,
                  "distance": rv3d.view_distance}
    STATE.result = result
    record = dict(result or {"miss": "nothing under the pointer"},
                  pointer=[x, y], pinned=STATE.pinned)
    context.window_manager.phong_probe = json.dumps(record)
    return result


class PHONG_OT_probe(Operator):
    """Point at a study object to see the formula there: n, L, R and e at the point, every
    light's terms, and what flat, Gouraud and Phong give it. Click pins the probe; Esc or
    right-click ends it"""

    bl_idname = "phong.probe"
    bl_label = "Probe"
    bl_options = {"REGISTER"}   # no UNDO: the probe changes nothing in the file

    @classmethod
    def poll(cls, context):
        return context.screen is not None and any(
            a.type == "VIEW_3D" for a in context.screen.areas)

    def invoke(self, context, event):
        from . import probe_draw
        from .export import ExportError
        area = context.area if context.area and context.area.type == "VIEW_3D" else next(
            a for a in context.screen.areas if a.type == "VIEW_3D")
        if STATE.running:
            self.report({"WARNING"}, "The probe is already running: Esc ends it")
            return {"CANCELLED"}
        STATE.dirty = True   # the scene may have changed since the last probe
        try:
            prepared_scene(context)
        except ExportError as exc:
            self.report({"ERROR"}, f"Probe: {exc}")
            return {"CANCELLED"}
        self._area = area
        STATE.running, STATE.pinned, STATE.result = True, False, None
        if _on_depsgraph_update not in bpy.app.handlers.depsgraph_update_post:
            bpy.app.handlers.depsgraph_update_post.append(_on_depsgraph_update)
        probe_draw.start(STATE)
        context.window_manager.modal_handler_add(self)
        if context.workspace is not None:
            context.workspace.status_text_set(
                "Probe: point at a study object  ·  click: pin / release  ·  "
                "Esc or right-click: end")
        area.tag_redraw()
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        from .export import ExportError
        area = self._area
        try:
            area.regions  # noqa: B018 - raises once the area is gone (a screen change)
        except ReferenceError:
            self._finish(context)
            return {"CANCELLED"}
        if event.type in {"ESC", "RIGHTMOUSE"} and event.value == "PRESS":
            self._finish(context)
            return {"CANCELLED"}
        region = _view_region(area, event)
        if region is None:
            return {"PASS_THROUGH"}
        pressed = event.type == "LEFTMOUSE" and event.value == "PRESS"
        if event.type == "MOUSEMOVE" and not STATE.pinned or pressed:
            if pressed:
                STATE.pinned = not STATE.pinned
            try:
                probe_at(context, area, region, event.mouse_x - region.x,
                         event.mouse_y - region.y)
            except ExportError as exc:
                self.report({"ERROR"}, f"Probe: {exc}")
                self._finish(context)
                return {"CANCELLED"}
            area.tag_redraw()
            return {"RUNNING_MODAL"} if pressed else {"PASS_THROUGH"}
        return {"PASS_THROUGH"}

    def _finish(self, context):
        from . import probe_draw
        probe_draw.stop()
        STATE.running = STATE.pinned = False
        STATE.result = None
        if _on_depsgraph_update in bpy.app.handlers.depsgraph_update_post:
            bpy.app.handlers.depsgraph_update_post.remove(_on_depsgraph_update)
        if context.workspace is not None:
            context.workspace.status_text_set(None)
        for area in context.screen.areas:
            if area.type == "VIEW_3D":
                area.tag_redraw()


class PHONG_PT_viewport_probe(Panel):
    """The Phong tab's Probe: point at a pixel, see the formula."""

    bl_label = "Probe"
    bl_idname = "PHONG_PT_viewport_probe"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Phong"
    bl_parent_id = "PHONG_PT_viewport"

    def draw(self, context):
        self.layout.operator(PHONG_OT_probe.bl_idname, icon="EYEDROPPER")


classes = (PHONG_OT_probe, PHONG_PT_viewport_probe)
_keymaps = []


def add_shortcut(keymaps, idname, keymap, space_type):
    """Shift+Alt+P runs ``idname`` in ``keymap`` (the add-on keyconfig; none in background
    mode); the (keymap, item) pair is appended to ``keymaps`` for unregister."""
    kc = bpy.context.window_manager.keyconfigs.addon if bpy.context.window_manager else None
    if kc is not None:
        km = kc.keymaps.new(name=keymap, space_type=space_type)
        keymaps.append((km, km.keymap_items.new(idname, "P", "PRESS", shift=True, alt=True)))


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.WindowManager.phong_probe = StringProperty(
        name="Last Probe", default="",
        description="The Phong Study probe's last reading, as JSON (runtime only)")
    add_shortcut(_keymaps, PHONG_OT_probe.bl_idname, "3D View", "VIEW_3D")


def unregister():
    from . import probe_draw
    probe_draw.stop()
    for km, kmi in _keymaps:
        km.keymap_items.remove(kmi)
    _keymaps.clear()
    if _on_depsgraph_update in bpy.app.handlers.depsgraph_update_post:
        bpy.app.handlers.depsgraph_update_post.remove(_on_depsgraph_update)
    del bpy.types.WindowManager.phong_probe
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
    STATE.prepared = STATE.polygons = STATE.result = None
    STATE.dirty, STATE.running = True, False
