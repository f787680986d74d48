"""A person's session in Blender's GUI with a saved study open (run by test_real_gui.py)::

    DISPLAY=:99 blender STUDY.blend --python gui_session.py -- OUT_DIR

What a person does, in order: open the sidebar (N over the viewport) and click the Phong tab;
click the object; look at the tab and at the Material tab of the Properties editor (every
control visible without scrolling, no label cut off, every control with a tooltip); switch the
viewport to Material Preview, look through the camera, click Flat, Gouraud, Phong and move the
light, in Material Preview and in Rendered view (each frame rendered with ``render.opengl`` for
the comparison with the evaluator, which the test does outside Blender); click Render Comparison
and Verify and watch their progress and their result.

Everything measured goes to OUT_DIR/result.json, the pictures beside it.
"""

import json
import os
import subprocess
import sys

import bpy

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from gui_driver import Driver  # noqa: E402

OUT = sys.argv[sys.argv.index("--") + 1]
D = Driver(OUT)
R = D.result


def addon(submodule):
    """A submodule of the installed extension (bl_ext.<repository>.phong_study.<submodule>)."""
    import importlib
    name = next(m for m in sys.modules if m.startswith("bl_ext.") and m.endswith(".phong_study"))
    return importlib.import_module(f"{name}.{submodule}")


def text_width(text):
    """Width in pixels of ``text`` in Blender's UI font at the widget size."""
    import blf
    prefs = bpy.context.preferences
    size = prefs.ui_styles[0].widget.points * prefs.system.ui_scale
    blf.size(0, size)
    return blf.dimensions(0, text)[0]


def describe(key, texts=None):
    """What control ``key`` shows and its tooltip: {'label', 'text', 'tooltip', 'kind',
    'value_text'}. label: the property-split label on its left (props), text: the text inside
    (operator buttons, enum values, checkboxes)."""
    if key.startswith("bpy.ops."):
        idname = key[len("bpy.ops."):].split("(")[0]
        module, name = idname.split(".")
        rna = getattr(getattr(bpy.ops, module), name).get_rna_type()
        cls = getattr(bpy.types, f"{module.upper()}_OT_{name}", None)
        text = rna.name
        tooltip = rna.description or getattr(cls, "bl_description", "")
        if cls is None:  # one of Blender's own operators
            return {"kind": "op", "label": None, "text": text, "tooltip": tooltip, "doc": None}
        text = (texts or {}).get(key, text)  # the text the panel gives the button, if its own
        if "mode='" in key:  # the sidebar's three mode buttons: per-mode tooltips
            mode = key.split("mode='")[1].split("'")[0]
            props = type("P", (), {"mode": mode})()
            tooltip = cls.description(bpy.context, props)
        return {"kind": "op", "label": None, "text": text, "tooltip": tooltip,
                "doc": " ".join((cls.__doc__ or "").split())}
    type_name, _, path = key.partition(":")
    path = path.split("[")[0]
    owner = {"Material": bpy.data.materials, "Scene": bpy.data.scenes,
             "Light": bpy.data.lights, "Object": bpy.data.objects}.get(type_name)
    info = {"kind": "prop", "label": None, "text": None, "tooltip": None, "doc": None}
    if owner is None:
        return info
    ob = bpy.context.view_layer.objects.active
    data = {"Material": ob.active_material if ob else None, "Scene": bpy.context.scene}.get(
        type_name)
    if data is None:
        return info
    head, _, attr = path.rpartition(".")
    struct = data.path_resolve(head) if head else data
    prop = struct.bl_rna.properties[attr]
    info["label"] = prop.name
    info["tooltip"] = prop.description
    if prop.type == "ENUM":
        info["text"] = next((i.name for i in prop.enum_items
                             if i.identifier == getattr(struct, attr)), None)
    elif prop.type == "BOOLEAN":
        info["text"], info["label"] = prop.name, None  # a checkbox's text is beside its box
    if key == "Material:phong_study.shading_mode":
        # Three buttons across the panel under a label of their own (not a property split):
        # their short names are measured against a third of the row (test_real_gui_tab.py).
        info["label"] = None
    return info


#: Operator button → the text its panel gives it, where not the operator's own name (filled by
#: drawn_labels from the panels' draw calls).
BUTTON_TEXTS = {}


class _Layout:
    """Stands in for a panel's UILayout to list the labels it draws and where: 'full' (the
    panel's width), 'split-left' / 'split-right' (a column of a property split); and the text
    it gives operator buttons."""

    def __init__(self, labels, place="full", split=None):
        self._labels, self._place, self._split = labels, place, split

    def _child(self, *args, **kw):
        return _Layout(self._labels, self._place)

    row = column = box = _child

    def split(self, *args, **kw):
        return _Layout(self._labels, self._place, split=[0])

    def column_flow(self, *args, **kw):
        return self._child()

    def _column_of_split(self, *args, **kw):
        side = "split-left" if self._split[0] == 0 else "split-right"
        self._split[0] += 1
        return _Layout(self._labels, side)

    def __getattribute__(self, name):
        if name == "column" and object.__getattribute__(self, "_split") is not None:
            return object.__getattribute__(self, "_column_of_split")
        return object.__getattribute__(self, name)

    def label(self, text="", icon="NONE", **kw):
        if text:
            self._labels.append({"text": text, "icon": icon not in ("NONE", "BLANK1")
                                 or icon == "BLANK1", "place": self._place})

    def operator(self, idname, text=None, **kw):
        return _Button(idname, text)

    def progress(self, text="", **kw):
        if text:
            self._labels.append({"text": text, "icon": False, "place": "full"})

    def __getattr__(self, name):  # prop, separator, progress...: not labels
        return lambda *args, **kw: _Anything()


class _Anything:
    def __setattr__(self, name, value):
        pass


class _Button:
    """An operator button being drawn: its key (as Blender's Copy Python Command gives it) is
    known once its properties are set."""

    def __init__(self, idname, text):
        object.__setattr__(self, "_idname", idname)
        object.__setattr__(self, "_text", text)
        self._record()

    def __setattr__(self, name, value):
        object.__setattr__(self, name, value)
        self._record()

    def _record(self):
        props = ", ".join(f"{k}={v!r}" for k, v in vars(self).items() if not k.startswith("_"))
        if self._text is not None:
            BUTTON_TEXTS[f"bpy.ops.{self._idname}({props})"] = self._text


def drawn_labels(v3d):
    """The labels the Phong tab's panels draw right now, with where they sit."""
    labels = []
    ui = D.region(v3d, "UI")
    ui_module = addon("ui")
    with bpy.context.temp_override(window=D.window, area=v3d, region=ui):
        for cls in ui_module.classes:
            if getattr(cls, "bl_category", "") != "Phong":
                continue
            if hasattr(cls, "poll") and not cls.poll(bpy.context):
                continue
            panel = type("P", (), {})()
            panel.layout = _Layout(labels)
            cls.draw(panel, bpy.context)
    return labels


def text_widths(texts):
    return {t: text_width(t) for t in texts if t}


def steps():
    v3d = D.area("VIEW_3D")
    view = D.region(v3d, "WINDOW")
    R["window"] = [D.window.width, D.window.height]
    R["ui_scale"] = bpy.context.preferences.system.ui_scale
    R["blender"] = bpy.app.version_string
    yield 2.0
    D.shot("01-opened.png")

    # The sidebar: N over the viewport, then the Phong tab (clicked down the tab strip).
    D.move(view.x + view.width // 2, view.y + view.height // 2)
    yield 0.3
    D.key("n")
    yield 1.0
    ui = D.region(v3d, "UI")
    for y in range(ui.height - 30, 0, -20):
        yield from D.click(ui.x + ui.width - 10, ui.y + y)
        yield 0.3
        if D.region(v3d, "UI").active_panel_category == "Phong":
            break
    R["phong_tab"] = D.region(v3d, "UI").active_panel_category

    # Click the sphere, as a person selects it.
    from bpy_extras.view3d_utils import location_3d_to_region_2d
    sphere = bpy.data.objects["Sphere"]
    view = D.region(v3d, "WINDOW")
    x, y = location_3d_to_region_2d(view, v3d.spaces.active.region_3d, sphere.location)
    yield from D.click(view.x + int(x), view.y + int(y))
    yield 1.0
    R["active_after_click"] = getattr(bpy.context.view_layer.objects.active, "name", None)
    D.move(view.x + 20, view.y + 20)
    yield 0.5
    D.shot("02-phong-tab.png")

    # Everything the tab shows, found by pointing.
    drawn_labels(v3d)  # also notes the texts the panels give their buttons
    ui = D.region(v3d, "UI")
    controls = yield from D.scan(v3d, ui, columns=(0.2, 0.5, 0.8), step=8)
    R["sidebar"] = {"region": [ui.x, ui.y, ui.width, ui.height], "controls": {}}
    for key in controls:
        rect = yield from D.extent(v3d, ui, key)
        R["sidebar"]["controls"][key] = {"rect": rect, **describe(key, BUTTON_TEXTS)}
    yield from material_tab()
    yield from scene_tab()
    yield from tooltip_shot(v3d, ui)
    R["labels"] = drawn_labels(v3d)
    texts = {c[k] for region in ("sidebar", "material_tab", "scene_tab")
             for c in R[region]["controls"].values() for k in ("label", "text")}
    R["view_on_open"] = bpy.context.scene.view_settings.view_transform
    yield from viewport_checks(v3d)
    yield from click_and_watch(v3d, "bpy.ops.phong.render_comparison()", "comparison")
    # Last Result shows one run: the comparison's image until Verify's run replaces it.
    R["comparison_path"] = bpy.path.abspath(bpy.context.scene.phong_study.comparison_path)
    yield from click_and_watch(v3d, "bpy.ops.phong.verify()", "verify")
    st = bpy.context.scene.phong_study
    R["last_result"] = {"has": st.has_result, "passed": st.passed, "summary": st.summary,
                        "max": st.max_error, "share": st.within_share,
                        "report": bpy.path.abspath(st.report_path),
                        "comparison": bpy.path.abspath(st.comparison_path)}
    R["labels_after_verify"] = drawn_labels(v3d)
    texts |= {lab["text"] for lab in R["labels"] + R["labels_after_verify"] +
              R.get("labels_while_running", [])}
    R["text_widths"] = text_widths(texts)


def material_tab():
    """The Properties editor's Material tab: every control it shows without scrolling."""
    props = yield from properties_tab("MATERIAL")
    R["properties_context"] = props.spaces.active.context
    window = D.region(props, "WINDOW")
    D.move(window.x + 5, window.y + 5)
    yield 0.5
    D.shot("03-material-tab.png")
    controls = yield from D.scan(props, window, columns=(0.5, 0.85), step=6)
    R["material_tab"] = {"region": [window.x, window.y, window.width, window.height],
                         "controls": {}}
    for key in controls:
        rect = yield from D.extent(props, window, key)
        R["material_tab"]["controls"][key] = {"rect": rect, **describe(key)}


def properties_tab(context):
    """Click down the Properties editor's tab column until it shows ``context``."""
    props = D.area("PROPERTIES")
    nav = D.region(props, "NAVIGATION_BAR")
    for y in range(nav.height - 12, 0, -12):
        yield from D.click(nav.x + nav.width // 2, nav.y + y)
        yield 0.25
        if props.spaces.active.context == context:
            break
    return props


def scene_tab():
    """Blender's own Scene tab, where a label is cut off at this width ("Background Scene"):
    the test checks that the cut-off rule flags it, so the rule can fail."""
    props = yield from properties_tab("SCENE")
    window = D.region(props, "WINDOW")
    controls = yield from D.scan(props, window, columns=(0.85,), step=6,
                                 bottom=window.height // 2)
    R["scene_tab"] = {"region": [window.x, window.y, window.width, window.height],
                      "controls": {}}
    for key in controls:
        rect = yield from D.extent(props, window, key)
        R["scene_tab"]["controls"][key] = {"rect": rect, **describe(key)}
    yield from properties_tab("MATERIAL")


def camera_frame(v3d):
    """The camera frame's [left, top] on screen (X coordinates) in the camera view."""
    from bpy_extras.view3d_utils import location_3d_to_region_2d
    scene = bpy.context.scene
    cam = scene.camera
    view = D.region(v3d, "WINDOW")
    points = [location_3d_to_region_2d(view, v3d.spaces.active.region_3d,
                                       cam.matrix_world @ v)
              for v in cam.data.view_frame(scene=scene)]
    left = min(p.x for p in points)
    top = max(p.y for p in points)
    x, y = D.to_screen(view.x + left, view.y + top)
    return [view.x + left, D.window.height - (view.y + top)], (x, y)


def capture(v3d, name, engine):
    """The viewport as a person sees it and the evaluator's scene files of that moment.

    Material Preview: ``render.opengl`` from the camera view, saved with the scene's view
    transform as an 8-bit PNG (what the viewport draws, at the render's pixels). Rendered view
    (Cycles draws it itself, which render.opengl cannot capture): a true screenshot of the
    camera frame at 1:1 zoom, cut out at the frame's pixels.
    """
    scene = bpy.context.scene
    path = os.path.join(OUT, f"{name}.png")
    view = D.region(v3d, "WINDOW")
    if v3d.spaces.active.shading.type == "RENDERED":
        shot = D.shot(f"{name}-screen.png")
        frame, _ = camera_frame(v3d)
        width = scene.render.resolution_x * scene.render.resolution_percentage // 100
        height = scene.render.resolution_y * scene.render.resolution_percentage // 100
        # The frame's corners sit on pixel boundaries or half a pixel off them: the test
        # searches the one-pixel neighbourhood, so cut one pixel more on each side.
        x0, y0 = int(frame[0]) - 1, int(frame[1]) - 1
        subprocess.run(["convert", shot, "-crop", f"{width + 2}x{height + 2}+{x0}+{y0}",
                        "+repage", path], check=True)
        R.setdefault("frames", {})[name] = frame
    else:
        if hasattr(scene.render.image_settings, "media_type"):  # 5.x: PNG needs IMAGE type
            scene.render.image_settings.media_type = "IMAGE"
        scene.render.image_settings.file_format = "PNG"
        scene.render.image_settings.color_mode = "RGB"
        scene.render.image_settings.color_depth = "8"
        with bpy.context.temp_override(window=D.window, area=v3d, region=view):
            bpy.ops.render.opengl(view_context=True)
        bpy.data.images["Render Result"].save_render(path, scene=scene)
    folder = os.path.join(OUT, name)
    os.makedirs(folder, exist_ok=True)
    # the viewport's own depsgraph: the scene file of what this viewport draws
    addon("export").scene_for_evaluator(bpy.context.evaluated_depsgraph_get(), scene,
                                        engine, 1).save(os.path.join(folder, "scene.json"))
    R.setdefault("captures", {})[name] = {
        "png": path, "scene": os.path.join(folder, "scene.json"),
        "view_transform": scene.view_settings.view_transform,
        "shading": v3d.spaces.active.shading.type,
        "mode": bpy.data.objects["Sphere"].active_material.phong_study.shading_mode,
        "light": list(bpy.data.objects["Key"].location)}


def settle():
    """Wait until the viewport has compiled its shaders and drawn again (Cycles' Rendered view
    refines for a few seconds: its samples land at jittered positions, so the interior of a
    face is exact from the first sample and the edges settle)."""
    for _ in range(600):
        if not bpy.app.is_job_running("SHADER_COMPILATION"):
            break
        yield 0.2
    v3d = D.area("VIEW_3D")
    if v3d.spaces.active.shading.type != "RENDERED":
        yield 1.0
        return
    # Cycles refines for as long as the machine's load makes it: wait until two screenshots of
    # the view, a second apart, are the same (its last sample drawn), at most a minute.
    view = D.region(v3d, "WINDOW")
    x0, y0 = D.to_screen(view.x, view.y + view.height)
    box = f"{view.width}x{view.height}+{x0}+{y0}"
    last = None
    for _ in range(60):
        yield 1.0
        now = D.grab(box)
        if now == last:
            break
        last = now


def shading_buttons(v3d):
    """The viewport header's four shading buttons (wireframe, solid, material preview,
    rendered), found by pointing along the header's right end: their centres, left to right."""
    header = D.region(v3d, "HEADER")
    xs = []
    for x in range(header.width - 4, max(0, header.width - 320), -3):
        D.move(header.x + x, header.y + header.height // 2)
        yield 0.04
        hit = D.probe(v3d, header)
        if hit is not None and hit[1].endswith("shading.type"):
            xs.append(x)
    # The four buttons touch: one run of hits, split in four equal buttons.
    lo, hi = min(xs), max(xs)
    width = (hi - lo) / 4
    return header, [int(lo + width * (k + 0.5)) for k in range(4)]


def viewport_checks(v3d):
    """Material Preview and Rendered view, through the camera: Flat, Gouraud and Phong clicked
    in the Phong tab, the light moved; every frame captured for the comparison."""
    header, centres = yield from shading_buttons(v3d)
    R["shading_buttons"] = centres
    view = D.region(v3d, "WINDOW")
    D.move(view.x + view.width // 2, view.y + view.height // 2)
    yield 0.2
    D.key("KP_0")  # look through the camera, as a person presses Numpad 0
    yield 1.0
    R["camera_view"] = v3d.spaces.active.region_3d.view_perspective
    # The overlays (grid, the selection outline, the 3D cursor on the sphere) are drawn over
    # the picture: off while the frames are compared, as a person would switch them off.
    v3d.spaces.active.overlay.show_overlays = False
    ui = D.region(v3d, "UI")
    key_light = bpy.data.objects["Key"]
    home = key_light.location.copy()
    for shading, engine in (("MATERIAL", "eevee"), ("RENDERED", "cycles")):
        for centre in centres:  # click each until the viewport shows this shading
            yield from D.click(header.x + centre, header.y + header.height // 2)
            yield 0.5
            if v3d.spaces.active.shading.type == shading:
                break
        R.setdefault("shading_clicked", []).append(v3d.spaces.active.shading.type)
        if shading == "RENDERED":  # the camera frame at the render's pixel size
            with bpy.context.temp_override(window=D.window, area=v3d, region=view):
                bpy.ops.view3d.zoom_camera_1_to_1()
            yield 0.5
        for mode in ("FLAT", "GOURAUD", "PHONG"):
            rect = R["sidebar"]["controls"][f"bpy.ops.phong.set_mode(mode='{mode}')"]["rect"]
            yield from D.click(ui.x + (rect[0] + rect[1]) // 2, ui.y + (rect[2] + rect[3]) // 2)
            yield from settle()
            capture(v3d, f"viewport-{shading.lower()}-{mode.lower()}", engine)
            key_light.location = home + type(home)((1.5, 0.5, -0.5))  # the light moves
            yield from settle()
            capture(v3d, f"viewport-{shading.lower()}-{mode.lower()}-moved", engine)
            if mode == "PHONG":
                D.shot(f"05-{shading.lower()}-phong.png")
            key_light.location = home
        if shading == "MATERIAL":
            # The same frame under AgX (Blender's default view transform): not the formula.
            scene = bpy.context.scene
            old = scene.view_settings.view_transform
            scene.view_settings.view_transform = "AgX"
            yield from settle()
            capture(v3d, "viewport-material-phong-agx", engine)
            scene.view_settings.view_transform = old
            yield from settle()
    v3d.spaces.active.overlay.show_overlays = True
    with bpy.context.temp_override(window=D.window, area=v3d, region=view):
        bpy.ops.view3d.view_center_camera()  # the camera frame fits the view again (Home)


def click_and_watch(v3d, key, name):
    """Click the button, take a screenshot while its progress shows, wait for the end."""
    ui = D.region(v3d, "UI")
    rect = R["sidebar"]["controls"][key]["rect"]
    wm = bpy.context.window_manager
    # What the sidebar last drew: the progress on screen now (-1: no operation running).
    drawn = []
    handle = bpy.types.SpaceView3D.draw_handler_add(
        lambda: drawn.append(wm.phong_study.progress if wm.phong_study.task else -1.0),
        (), "UI", "POST_PIXEL")
    yield from D.click(ui.x + (rect[0] + rect[1]) // 2, ui.y + (rect[2] + rect[3]) // 2)
    seen, shot = [], False
    try:
        for _ in range(6000):
            yield 0.02
            task = wm.phong_study.task
            if task:
                step = f"{task}: {wm.phong_study.step} ({wm.phong_study.progress:.2f})"
                if not seen or seen[-1] != step:
                    seen.append(step)
                if not shot and drawn and drawn[-1] >= 0.25:  # on screen, half-way or more
                    D.shot(f"06-{name}-progress.png")
                    R.setdefault("labels_while_running", []).extend(drawn_labels(v3d))
                    shot = True
            elif seen:
                break
    finally:
        bpy.types.SpaceView3D.draw_handler_remove(handle, "UI")
    R[f"{name}_steps"] = seen
    yield 1.0
    D.move(ui.x + 20, ui.y + 20)  # out of the way, so no tooltip covers the result
    yield 0.5
    D.shot(f"07-{name}-done.png")


def tooltip_shot(v3d, ui):
    """Rest the pointer on Verify: Blender shows its tooltip (the operator's docstring)."""
    rect = R["sidebar"]["controls"]["bpy.ops.phong.verify()"]["rect"]
    x, y = ui.x + (rect[0] + rect[1]) // 2, ui.y + (rect[2] + rect[3]) // 2
    D.move(x, y)
    yield 0.1
    D.shot("04-before-tooltip.png")
    # Blender shows the tooltip after a delay that grows with the machine's load: wait until the
    # box under the pointer changes (at most 15 s), then take the picture the test judges.
    sx, sy = D.to_screen(x, y)
    box = f"600x115+{max(0, sx - 300)}+{sy + 5}"
    empty = D.grab(box)
    for _ in range(30):
        yield 0.5
        if D.grab(box) != empty:
            yield 0.5  # the tooltip's text is drawn in the frame after its box
            break
    D.shot("04-tooltip.png")
    R["tooltip_at"] = [sx, sy]


if __name__ == "__main__":  # run by Blender; gui_tab_session.py imports the helpers above
    D.run(steps(), first_wait=4.0)
json.dumps  # noqa: B018 - the driver writes result.json
