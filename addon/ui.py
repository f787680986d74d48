"""Panels: Material tab "Phong Study", Light data "Phong Study", and the 3D Viewport sidebar tab
"Phong" (apply / restore, quick mode switching, render, compare, verify, last result)."""

import bpy
from bpy.types import Panel

from . import properties
from .livelinks import SUPPORTED_LIGHT_TYPES


def _active_study_material(context):
    ob = context.object
    if ob is None or ob.type != "MESH":
        return None
    material = ob.active_material
    if material is not None and material.phong_study.is_study:
        return material
    return None


def _wrapped_label(layout, context, text, icon="NONE"):
    """``text`` as label lines that fit the region's width (a label never wraps by itself)."""
    import textwrap
    region = getattr(context, "region", None)
    scale = context.preferences.system.ui_scale if getattr(context, "preferences", None) else 1
    # About 7 px per character of Blender's UI font at scale 1, less the panel's margins.
    width = max(20, int(((region.width if region else 300) - 30) / (7 * scale)))
    col = layout.column(align=True)
    for k, line in enumerate(textwrap.wrap(text, width) or [""]):
        col.label(text=line, icon=icon if k == 0 else "BLANK1" if icon != "NONE" else "NONE")


def _draw_material_settings(layout, settings):
    layout.prop(settings, "shading_mode")
    layout.prop(settings, "backend")
    layout.prop(settings, "specular_model")
    col = layout.column()
    col.prop(settings, "ambient")
    col.prop(settings, "diffuse")
    col.prop(settings, "specular")
    col.prop(settings, "exponent")


class PHONG_PT_material(Panel):
    """The study material's coefficients and shading mode."""

    bl_label = "Phong Study"
    bl_idname = "PHONG_PT_material"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "material"

    @classmethod
    def poll(cls, context):
        return getattr(context, "material", None) is not None

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        material = context.material
        settings = material.phong_study
        if not settings.is_study:
            layout.label(text="Not a study material", icon="INFO")
            layout.operator("phong.apply_study", icon="SHADING_RENDERED")
            return
        _draw_material_settings(layout, settings)
        if settings.source is not None:
            layout.label(text=f"Stands in for '{settings.source.name}'", icon="MATERIAL")
        ob = context.object
        if ob is not None and ob.phong_study.applied:
            layout.operator("phong.restore", icon="LOOP_BACK")


class PHONG_PT_light(Panel):
    """The light's c_l for the study: intensity and optional attenuation."""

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
        layout.prop(light, "color")
        layout.prop(settings, "intensity")
        layout.prop(settings, "use_attenuation")
        col = layout.column()
        col.active = settings.use_attenuation and light.type != "SUN"
        col.prop(settings, "attenuation")


class PHONG_PT_viewport(Panel):
    """Quick access: apply / restore and the shading mode of the selected objects."""

    bl_label = "Phong Study"
    bl_idname = "PHONG_PT_viewport"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Phong"

    def draw(self, context):
        layout = self.layout
        row = layout.row(align=True)
        row.operator("phong.apply_study", icon="SHADING_RENDERED")
        row.operator("phong.restore", icon="LOOP_BACK")
        material = _active_study_material(context)
        if material is None:
            layout.label(text="Select a mesh and apply the study", icon="INFO")
            return
        layout.label(text=material.name, icon="MATERIAL")
        layout.prop(material.phong_study, "shading_mode", expand=True)
        col = layout.column(align=True)
        col.label(text="All selected:")
        row = col.row(align=True)
        for ident, name, _ in properties.SHADING_MODES:
            row.operator("phong.set_mode", text=name.split(" ")[0]).mode = ident
        layout.use_property_split = True
        layout.use_property_decorate = False
        _draw_material_settings(layout, material.phong_study)


class PHONG_PT_viewport_render(Panel):
    """Study render settings and the render / compare / verify buttons."""

    bl_label = "Render & Verify"
    bl_idname = "PHONG_PT_viewport_render"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Phong"
    bl_parent_id = "PHONG_PT_viewport"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        settings = context.scene.phong_study
        layout.prop(settings, "engine")
        layout.prop(settings, "aa_samples")
        layout.prop(settings, "output_dir")
        layout.prop(settings, "use_engine_tolerance")
        sub = layout.column()
        sub.active = not settings.use_engine_tolerance
        sub.prop(settings, "tolerance")
        col = layout.column(align=True)
        col.operator("phong.render_study", icon="RENDER_STILL")
        col.operator("phong.render_comparison", icon="IMAGE")
        col.operator("phong.verify", icon="CHECKMARK")


class PHONG_PT_viewport_result(Panel):
    """The last Verify: max error, share within tolerance, render time, report."""

    bl_label = "Last Result"
    bl_idname = "PHONG_PT_viewport_result"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Phong"
    bl_parent_id = "PHONG_PT_viewport"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.phong_study
        if not settings.has_result:
            layout.label(text="No verify run yet")
        else:
            if settings.passed:
                layout.label(text=f"Passed · {settings.last_mode}", icon="CHECKMARK")
            else:
                layout.label(text=f"Failed · {settings.last_mode}", icon="ERROR")
            if settings.summary:
                _wrapped_label(layout, context, settings.summary)
            col = layout.column()
            col.enabled = False  # results are read, not edited
            col.prop(settings, "max_error")
            col.prop(settings, "within_share")
            col.prop(settings, "render_time")
            col.prop(settings, "report_path")
        if settings.comparison_path:
            col = layout.column()
            col.enabled = False
            col.prop(settings, "comparison_path")


# Parents before children.
classes = (
    PHONG_PT_material,
    PHONG_PT_light,
    PHONG_PT_viewport,
    PHONG_PT_viewport_render,
    PHONG_PT_viewport_result,
)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)


def unregister():
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
