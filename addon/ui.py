"""Panels: Material tab "Phong Study", Light data "Phong Study", and the 3D Viewport sidebar tab
"Phong".

The sidebar tab is laid out as Blender's own panels are: one control per thing, labels on the
left of a property split, sub-panels a person can fold; every text fits the sidebar's width
(long ones are wrapped in Blender's UI font, one thought per sentence).
- **Phong Study**: Apply / Restore, the shading mode of the selected study objects as one
  row of three buttons (the mode the active material shows is pressed in), what to do when the
  active object has no study material, and a warning with a Study View button when the view
  settings are not the study's (the viewport is then not the formula's colours).
- **Material**: the active object's study material (the coefficients, specular model,
  backend; the OSL backend is shown unavailable, with the reason, where this Blender has none).
- **Render & Verify**: the engine (Blender's own: ``scene.render.engine``), samples, output
  folder (``//`` is the .blend's folder), tolerance and the three render buttons, with a
  progress bar while one of them runs, and where the study's picture is (F12 is Blender's).
- **Last Result**: the last run (Render Study, Render Comparison or Verify): what it was, when,
  Verify's verdict and numbers, its files in full with Open Folder and Copy Path; out of date,
  with the reason, once the scene, the mode or the study changed (``last_result``).
"""

import bpy
from bpy.types import Panel

from blender_phong import variants

from . import environment, properties
from .livelinks import SUPPORTED_LIGHT_TYPES, known_lights, study_color, study_intensity

#: Short names of the modes for the sidebar's row of three buttons (the enum's own names, such
#: as "Gouraud · per vertex", do not fit a third of the sidebar).
_MODE_SHORT = {ident: name.split(" ")[0] for ident, name, _ in properties.SHADING_MODES}


def _active_study_material(context):
    ob = context.object
    if ob is None or ob.type != "MESH":
        return None
    material = ob.active_material
    if material is not None and material.phong_study.is_study:
        return material
    return None


#: Room a label does not get in a sidebar panel, at UI scale 1 (px): the sidebar's tab strip,
#: the panel's margins on both sides and the text's own padding (measured in Blender 5.2's
#: sidebar: a 285-px region gives a full-width label 225 px of text).
_PANEL_MARGINS = 64
#: Width of an icon in front of a label, at UI scale 1 (px): Blender's widget unit.
_ICON_WIDTH = 20


def _text_width(context):
    """A function giving the width in pixels of a text in Blender's UI font, and the room a
    full-width label has in this region."""
    region = getattr(context, "region", None)
    preferences = getattr(context, "preferences", None)
    scale = preferences.system.ui_scale if preferences is not None else 1.0
    room = (region.width if region is not None else 300) - _PANEL_MARGINS * scale
    try:
        import blf
        blf.size(0, preferences.ui_styles[0].widget.points * scale)
        blf.dimensions(0, "x")
        return (lambda text: blf.dimensions(0, text)[0]), room, scale
    except Exception:  # no font here (bpy as a module in some builds): an estimate
        return (lambda text: 6.5 * scale * len(text)), room, scale


def _fit_lines(pieces, joiner, fits):
    """Greedy line filling: ``pieces`` joined by ``joiner`` into lines ``fits`` accepts (a piece
    too long for a line of its own is split by characters)."""
    lines, line = [], ""
    for piece in pieces:
        candidate = line + joiner + piece if line else piece
        if fits(candidate) or not line:
            line = candidate
        else:
            lines.append(line)
            line = piece
        while not fits(line) and len(line) > 1:
            cut = len(line) - 1
            while cut > 1 and not fits(line[:cut]):
                cut -= 1
            lines.append(line[:cut])
            line = line[cut:]
    return lines + [line] if line else lines or [""]


def _wrapped_label(layout, context, text, icon="NONE"):
    """``text`` as label lines that fit the region's width (a label never wraps by itself),
    measured in Blender's UI font."""
    width, room, scale = _text_width(context)
    if icon != "NONE":
        room -= _ICON_WIDTH * scale
    lines = _fit_lines(text.split(), " ", lambda t: width(t) <= room)
    col = layout.column(align=True)
    for k, line in enumerate(lines):
        col.label(text=line, icon=icon if k == 0 else ("BLANK1" if icon != "NONE" else "NONE"))
    return col


def _notes(layout, context, sentences, icon="INFO"):
    """Short sentences, one thought each: each on lines of its own, the icon on the first."""
    col = layout.column(align=True)
    for k, sentence in enumerate(sentences):
        _wrapped_label(col, context, sentence, icon=icon if k == 0 else "BLANK1")
    return col


def _wrapped_path(layout, context, path, icon="FILE"):
    """A path in full, broken after its separators where the region is too narrow."""
    import os
    width, room, scale = _text_width(context)
    room -= _ICON_WIDTH * scale
    parts = path.split(os.sep)
    pieces = [p + os.sep for p in parts[:-1]] + [parts[-1]]
    lines = _fit_lines([p for p in pieces if p], "", lambda t: width(t) <= room)
    col = layout.column(align=True)
    for k, line in enumerate(lines):
        col.label(text=line, icon=icon if k == 0 else "BLANK1")
    return col


def _split_label(layout, text):
    """A property-split row for a control that is not a property (its label on the left, right
    aligned, as ``use_property_split`` draws it). Returns the right-hand column."""
    split = layout.split(factor=0.4, align=True)
    left = split.column()
    left.alignment = "RIGHT"
    left.label(text=text)
    return split.column()


def _draw_backend(layout, settings):
    """The backend as two buttons, OSL unavailable (greyed, with the reason) where this Blender
    cannot render it."""
    reason = environment.osl_unavailable_reason()
    row = _split_label(layout, "Backend").row(align=True)
    row.use_property_split = False  # prop_enum would draw a label of its own
    row.prop_enum(settings, "backend", "NODES")
    sub = row.row(align=True)
    sub.enabled = reason is None
    sub.prop_enum(settings, "backend", "OSL")
    if reason is not None:
        # Full width, short enough for the narrowest sidebar (tests/real_blender checks that no
        # label is cut off); environment.osl_unavailable_reason() has the long form.
        if settings.backend == "OSL":
            layout.label(text="No OSL here: use Nodes", icon="ERROR")
        else:
            layout.label(text="This Blender has no OSL", icon="INFO")


def _draw_mode(layout, settings):
    """The material's shading mode as three buttons with short names, the panel's full width
    under their label (the enum's own names, such as "Gouraud · per vertex", are cut off in a
    property split, and so is "Gouraud" in a third of its right column at the Properties
    editor's default width; the tooltip has the full names)."""
    col = layout.column(align=True)
    col.use_property_split = False
    col.label(text="Shading Mode")
    row = col.row(align=True)
    for ident, _, _ in properties.SHADING_MODES:
        row.prop_enum(settings, "shading_mode", ident, text=_MODE_SHORT[ident])


def _draw_coefficients(layout, settings):
    layout.prop(settings, "specular_model")
    col = layout.column()
    col.prop(settings, "ambient")
    col.prop(settings, "diffuse")
    col.prop(settings, "specular")
    col.prop(settings, "exponent")


class PHONG_PT_material(Panel):
    """The study material's shading mode, backend and coefficients."""

    bl_label = "Phong Study"
    bl_idname = "PHONG_PT_material"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "material"
    # Add-on panels can only follow Blender's own (bl_order >= 0, ties in registration order):
    # this one comes after Surface and Settings, before Viewport Display (order 10). Kept short
    # so it is visible without scrolling in a 1000-px-high window (tests/real_blender checks).

    @classmethod
    def poll(cls, context):
        material = getattr(context, "material", None)
        return material is not None and material.phong_study.is_study

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        settings = context.material.phong_study
        _draw_mode(layout, settings)
        _draw_backend(layout, settings)
        _draw_coefficients(layout, settings)
        if settings.source is not None:
            layout.label(text=f"Stands in for '{settings.source.name}'", icon="MATERIAL")
        ob = context.object
        if ob is not None and ob.phong_study.applied:
            layout.operator("phong.restore", icon="LOOP_BACK")


class PHONG_PT_material_apply(Panel):
    """For a material that is not a study material: how to make one (closed by default, so the
    user's own material work is not cluttered)."""

    bl_label = "Phong Study"
    bl_idname = "PHONG_PT_material_apply"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "material"
    bl_options = {"DEFAULT_CLOSED"}

    @classmethod
    def poll(cls, context):
        material = getattr(context, "material", None)
        return material is not None and not material.phong_study.is_study

    def draw(self, context):
        layout = self.layout
        layout.label(text="Not a study material", icon="INFO")
        layout.operator("phong.apply_study", icon="SHADING_RENDERED")


class PHONG_PT_light(Panel):
    """The light's c_l for the study, from Blender's own Color, Power and Exposure, and the
    study's optional attenuation."""

    bl_label = "Phong Study"
    bl_idname = "PHONG_PT_light"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "data"

    @classmethod
    def poll(cls, context):
        return getattr(context, "light", None) is not None

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        light = context.light
        settings = light.phong_study
        if light.type not in SUPPORTED_LIGHT_TYPES:  # the lights the builders wire up
            layout.label(text=f"{light.type.title()} lights are not part of the study",
                         icon="ERROR")
            return
        # Which lights render is the render depsgraph's answer, kept from the last study call
        # (a panel cannot render to ask): a light it does not have lights nothing.
        known = known_lights(context.scene)
        ob = getattr(context, "object", None)
        if known is not None and ob is not None and ob.data == light and ob not in known:
            layout.label(text="Not in the render (hidden, excluded or in another view "
                              "layer): it does not light the study", icon="INFO")
        # The study reads Blender's own fields above (livelinks.study_intensity): say how.
        power, unit = ("Strength", "π") if light.type == "SUN" else ("Power", "4π²")
        col = layout.column(align=True)
        col.label(text=f"c_l = Color × {power} / {unit}", icon="LIGHT")
        scale = study_intensity(light)
        r, g, b = study_color(light)
        col.label(text=f"= {scale:.4g} × ({r:.3g}, {g:.3g}, {b:.3g})")
        layout.prop(settings, "use_attenuation")
        col = layout.column()
        col.active = settings.use_attenuation and light.type != "SUN"
        col.prop(settings, "attenuation")


class _SidebarPanel:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Phong"


class PHONG_PT_viewport(_SidebarPanel, Panel):
    """Apply / restore, and the shading mode of the selected study objects."""

    bl_label = "Phong Study"
    bl_idname = "PHONG_PT_viewport"

    def draw(self, context):
        layout = self.layout
        row = layout.row(align=True)
        row.operator("phong.apply_study", icon="SHADING_RENDERED")
        # "Restore Originals" only just fits half the default sidebar (tests/real_blender).
        row.operator("phong.restore", text="Restore", icon="LOOP_BACK")
        material = _active_study_material(context)
        if material is None:
            _notes(layout, context, [_no_study_hint(context)])
            return
        layout.label(text="Shading Mode")
        row = layout.row(align=True)
        for ident, _, _ in properties.SHADING_MODES:
            row.operator("phong.set_mode", text=_MODE_SHORT[ident],
                         depress=material.phong_study.shading_mode == ident).mode = ident
        _draw_view_warning(layout, context)


def _no_study_hint(context):
    """What to do when the active object shows no study material, for the case at hand."""
    ob = context.object
    if ob is None:
        return "Select a mesh, then click Apply Study."
    if ob.type != "MESH":
        return f"'{ob.name}' is not a mesh: select a mesh, then click Apply Study."
    if ob.phong_study.applied:
        return f"The active slot of '{ob.name}' has no study material."
    return f"Click Apply Study to give '{ob.name}' a study material."


def _draw_view_warning(layout, context):
    """Say so when the viewport does not show the formula's colours (the view settings are not
    the study's), with the button that puts the study's back."""
    from . import view_settings
    differ = view_settings.differences(context.scene)
    if not differ:
        return
    box = layout.box()
    _notes(box, context, ["The viewport is not the formula.",
                          "Changed: " + ", ".join(differ) + "."], icon="ERROR")
    box.operator("phong.study_view", icon="RESTRICT_VIEW_OFF")


class PHONG_PT_viewport_material(_SidebarPanel, Panel):
    """The active object's study material."""

    bl_label = "Material"
    bl_idname = "PHONG_PT_viewport_material"
    bl_parent_id = "PHONG_PT_viewport"

    @classmethod
    def poll(cls, context):
        return _active_study_material(context) is not None

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        material = _active_study_material(context)
        layout.label(text=material.name, icon="MATERIAL")
        _draw_backend(layout, material.phong_study)
        _draw_coefficients(layout, material.phong_study)


class PHONG_PT_viewport_render(_SidebarPanel, Panel):
    """Study render settings and the render / compare / verify buttons."""

    bl_label = "Render & Verify"
    bl_idname = "PHONG_PT_viewport_render"
    bl_parent_id = "PHONG_PT_viewport"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        scene = context.scene
        settings = scene.phong_study
        layout.prop(settings, "engine")
        if variants.engine_of(scene.render.engine) is None:
            _notes(layout, context, [f"Blender renders with {_engine_name(scene)}: "
                                     "F12 is not the study.",
                                     f"The study renders with {_engine_label(settings)}."])
        layout.prop(settings, "aa_samples")
        layout.prop(settings, "output_dir")
        if settings.output_dir.startswith("//") and not bpy.data.filepath:
            _notes(layout, context, ["'//' is the .blend file's folder: save the file first."])
        layout.prop(settings, "use_engine_tolerance")
        sub = layout.column()
        sub.active = not settings.use_engine_tolerance
        sub.prop(settings, "tolerance")
        layout.prop(settings, "reference_exr")
        col = layout.column(align=True)
        col.operator("phong.render_study", icon="RENDER_STILL")
        col.operator("phong.render_comparison", icon="IMAGE")
        col.operator("phong.verify", icon="CHECKMARK")
        col.operator("phong.export_handout", icon="EXPORT")
        running = context.window_manager.phong_study
        if running.task:
            # The step alone fits the bar; the status bar says which operation it is.
            layout.progress(factor=running.progress, type="BAR", text=running.step)
        elif running.notice:
            _notes(layout, context, [running.notice], icon="CANCEL")
        # Below the buttons, so the buttons stay where they were before the first study call.
        from .visibility import LAST  # the answer of the last study call (a panel cannot render)
        if context.scene.name in LAST:
            _wrapped_label(layout, context, LAST[context.scene.name], icon="SCENE_DATA")
        # F12 is Blender's render with Blender's settings (thousands of samples, the denoiser):
        # slow, and not what Verify checks. Say where the study's picture is.
        _notes(layout, context, ["F12 uses Blender's own render settings.",
                                 "The study's picture: Render Study."])


def _engine_name(scene):
    engine = scene.render.engine
    names = {"BLENDER_WORKBENCH": "Workbench"}
    return names.get(engine, engine.replace("_", " ").title())


def _engine_label(settings):
    return variants.label(variants.ENGINES, settings.engine)


class PHONG_PT_viewport_result(_SidebarPanel, Panel):
    """The last run (Render Study, Render Comparison or Verify): what it was and when, Verify's
    verdict in words and its numbers, and its files (open the folder, copy the path); greyed
    out, with the reason, once the scene, the mode or the study has changed since."""

    bl_label = "Last Result"
    bl_idname = "PHONG_PT_viewport_result"
    bl_parent_id = "PHONG_PT_viewport"

    def draw(self, context):
        from . import last_result
        layout = self.layout
        scene = context.scene
        settings = scene.phong_study
        if not settings.has_result:
            layout.label(text="No run yet")
            return
        stale = last_result.stale_reason(scene)
        if stale is not None:
            _notes(layout, context, ["Out of date: " + stale.rstrip(".") + "."], icon="ERROR")
        body = layout.column()
        body.active = stale is None  # greyed: it describes the scene as it was
        verified = settings.result_kind == last_result.VERIFY
        icon = ("CHECKMARK" if settings.passed else "ERROR") if verified else "RENDER_STILL"
        _wrapped_label(body, context, settings.last_mode, icon=icon)
        _wrapped_label(body, context, settings.result_when, icon="TIME")
        if verified and settings.summary:
            _wrapped_label(body, context, settings.summary)
        # Results are read, not edited: text, not greyed-out fields.
        col = body.column(align=True)
        if verified:
            col.label(text=f"Max error {settings.max_error:.2g}")
            col.label(text=f"Within tolerance {settings.within_share:.1%}")
        col.label(text=f"Render {settings.render_time:.2f} s")
        for path in last_result.files(scene):
            _draw_file(body, context, path)


def _draw_file(layout, context, path):
    """A result file: its path in full, and the folder and the path one click away."""
    import os
    _wrapped_path(layout, context, path, icon="IMAGE" if path.endswith(".png") else "FILE")
    row = layout.row(align=True)
    row.enabled = os.path.exists(path)
    row.operator("phong.open_folder", icon="FILE_FOLDER").path = path
    row.operator("phong.copy_path", icon="COPYDOWN").path = path


# Parents before children.
classes = (
    PHONG_PT_material,
    PHONG_PT_material_apply,
    PHONG_PT_light,
    PHONG_PT_viewport,
    PHONG_PT_viewport_material,
    PHONG_PT_viewport_render,
    PHONG_PT_viewport_result,
)


# Blender's own helper: registers ``classes`` in order, unregisters them in reverse.
register, unregister = bpy.utils.register_classes_factory(classes)
