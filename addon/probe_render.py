"""The probe on a study render in the Image Editor: click a pixel, see it judged.

``PHONG_OT_probe_render`` (the Image Editor sidebar's Phong tab, or Shift+Alt+P over the image)
works on an image inside a study render's folder: ``render.exr`` itself, or Verify's heat-map
(``diff.png``, the render's pixels enlarged k times with the colour bar on the right) beside it.
The folder's ``scene.json`` is evaluated and the render judged once (``blender_phong.probe.
judge_render``: the verdict's own rule, candidates included), cached per folder and file times;
a click then reads one pixel: the expected value, the rendered value, the error, the candidate
it matched and whether it is within the tolerance. Esc or a right-click ends the probe. It
changes nothing (no undo step); the last reading is JSON in ``window_manager.phong_probe``.
"""

import json
import os

import bpy
from bpy.types import Operator, Panel

RENDER = "render.exr"
SCENE = "scene.json"


class _State:
    key = None            # (folder, render mtime, scene mtime, tolerance) of ``judged``
    judged = None         # blender_phong.probe.RenderJudged
    reading = None        # the last reading (dict) and where it was taken
    lines = ()
    pointer = None
    area = None
    running = False


STATE = _State()


def study_folder(image):
    """The study render folder holding ``image`` (render.exr and scene.json in it), or
    ValueError naming what is missing."""
    path = bpy.path.abspath(image.filepath) if image.filepath else ""
    here = os.path.dirname(path)
    # the render's own folder, or the report folder inside it (Verify's heat-map)
    for folder in (here, os.path.dirname(here)):
        if path and all(os.path.isfile(os.path.join(folder, n)) for n in (RENDER, SCENE)):
            return folder
    raise ValueError(f"'{image.name}' is not in a study render's folder: no {RENDER} and "
                     f"{SCENE} beside it (Render Study and Verify write them)")


def judged_render(image, tolerance=None):
    """The render of ``image``'s study folder judged against its scene (cached)."""
    folder = study_folder(image)
    render, scene = os.path.join(folder, RENDER), os.path.join(folder, SCENE)
    key = (folder, os.path.getmtime(render), os.path.getmtime(scene), tolerance)
    if STATE.key != key:
        from blender_phong import probe as core
        from blender_phong.scene import Scene

        from .comparison import load_linear_rgb
        STATE.judged = core.judge_render(Scene.load(scene), load_linear_rgb(render), tolerance)
        STATE.key = key
    return STATE.judged


def probe_render_at(context, image, u, v):
    """Read the pixel of ``image`` at image coordinates (u, v); stores and returns the reading
    (None outside the render's pixels)."""
    from blender_phong import probe as core
    settings = getattr(context.scene, "phong_study", None)
    tol = None if settings is None or settings.use_engine_tolerance else settings.tolerance
    judged = judged_render(image, tol)
    h, w = judged.render.shape[:2]
    xy = core.pixel_at(tuple(image.size), (w, h), u, v)
    reading = None if xy is None else core.render_pixel(judged, *xy)
    STATE.reading = reading
    STATE.lines = core.render_lines(reading) if reading else ("outside the render's pixels",)
    context.window_manager.phong_probe = json.dumps(
        {"render": reading, "image": image.name, "uv": [u, v]})
    return reading


def _draw(state):
    area = bpy.context.area
    if not state.lines or state.pointer is None or area is None or \
            area.as_pointer() != state.area:
        return
    import blf
    import gpu
    from gpu_extras.batch import batch_for_shader
    scale = bpy.context.preferences.system.ui_scale
    blf.size(0, 11 * scale)
    line, gap = 15 * scale, 8 * scale
    width = max(blf.dimensions(0, s)[0] for s in state.lines) + 2 * gap
    height = line * len(state.lines) + gap
    x, y = state.pointer
    region = bpy.context.region
    x0 = x + 20 * scale if x + 20 * scale + width < region.width else max(x - 20 * scale - width,
                                                                          0)
    y1 = max(min(y - 12 * scale, region.height), height)
    shader = gpu.shader.from_builtin("UNIFORM_COLOR")
    batch = batch_for_shader(shader, "TRIS", {"pos": [
        (x0, y1 - height), (x0 + width, y1 - height), (x0 + width, y1),
        (x0, y1 - height), (x0 + width, y1), (x0, y1)]})
    shader.bind()
    shader.uniform_float("color", (0.0, 0.0, 0.0, 0.75))
    gpu.state.blend_set("ALPHA")
    batch.draw(shader)
    gpu.state.blend_set("NONE")
    blf.color(0, 1.0, 1.0, 1.0, 1.0)
    for i, text in enumerate(state.lines):
        blf.position(0, x0 + gap, y1 - gap / 2 - line * (i + 1) + 4 * scale, 0)
        blf.draw(0, text)


_handle = []


class PHONG_OT_probe_render(Operator):
    """Click a pixel of a study render (or of Verify's heat-map) to see it judged: the
    expected value, the rendered value, the error and the candidate it matched. Esc or
    right-click ends it"""

    bl_idname = "phong.probe_render"
    bl_label = "Probe Render"
    bl_options = {"REGISTER"}   # no UNDO: it changes nothing in the file

    @classmethod
    def poll(cls, context):
        space = context.space_data
        return context.area is not None and context.area.type == "IMAGE_EDITOR" and \
            getattr(space, "image", None) is not None

    def invoke(self, context, event):
        image = context.space_data.image
        try:
            judged_render(image)
        except (ValueError, OSError, RuntimeError) as exc:
            self.report({"ERROR"}, f"Probe Render: {exc}")
            return {"CANCELLED"}
        self._area = context.area
        STATE.running, STATE.area, STATE.lines = True, context.area.as_pointer(), ()
        if not _handle:
            _handle.append(bpy.types.SpaceImageEditor.draw_handler_add(
                _draw, (STATE,), "WINDOW", "POST_PIXEL"))
        context.window_manager.modal_handler_add(self)
        if context.workspace is not None:
            context.workspace.status_text_set("Probe Render: click a pixel  ·  Esc or "
                                              "right-click: end")
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        area = self._area
        try:
            regions = area.regions
        except ReferenceError:
            self._finish(context)
            return {"CANCELLED"}
        if event.type in {"ESC", "RIGHTMOUSE"} and event.value == "PRESS":
            self._finish(context)
            return {"CANCELLED"}
        if event.type != "LEFTMOUSE" or event.value != "PRESS":
            return {"PASS_THROUGH"}
        region = next((r for r in regions if r.type == "WINDOW"
                       and r.x <= event.mouse_x < r.x + r.width
                       and r.y <= event.mouse_y < r.y + r.height), None)
        if region is None:
            return {"PASS_THROUGH"}
        x, y = event.mouse_x - region.x, event.mouse_y - region.y
        u, v = region.view2d.region_to_view(x, y)
        STATE.pointer = (x, y)
        try:
            probe_render_at(context, area.spaces.active.image, u, v)
        except (ValueError, OSError, RuntimeError) as exc:
            self.report({"ERROR"}, f"Probe Render: {exc}")
        area.tag_redraw()
        return {"RUNNING_MODAL"}

    def _finish(self, context):
        STATE.running = False
        STATE.lines, STATE.pointer = (), None
        while _handle:
            bpy.types.SpaceImageEditor.draw_handler_remove(_handle.pop(), "WINDOW")
        if context.workspace is not None:
            context.workspace.status_text_set(None)
        for area in context.screen.areas:
            if area.type == "IMAGE_EDITOR":
                area.tag_redraw()


class PHONG_PT_image_probe(Panel):
    """The Image Editor's Phong tab: Probe Render and its last reading."""

    bl_label = "Phong Study"
    bl_idname = "PHONG_PT_image_probe"
    bl_space_type = "IMAGE_EDITOR"
    bl_region_type = "UI"
    bl_category = "Phong"

    def draw(self, context):
        layout = self.layout
        layout.operator("phong.probe_render", icon="EYEDROPPER")
        col = layout.column(align=True)
        for text in STATE.lines:
            col.label(text=text)


classes = (PHONG_OT_probe_render, PHONG_PT_image_probe)
_keymaps = []


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    from .probe import add_shortcut
    add_shortcut(_keymaps, PHONG_OT_probe_render.bl_idname, "Image", "IMAGE_EDITOR")


def unregister():
    while _handle:
        bpy.types.SpaceImageEditor.draw_handler_remove(_handle.pop(), "WINDOW")
    for km, kmi in _keymaps:
        km.keymap_items.remove(kmi)
    _keymaps.clear()
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
    STATE.key = STATE.judged = STATE.reading = None
    STATE.running = False
