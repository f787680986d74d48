"""Study settings stored on Blender data, the Cycles add-on's way: one PropertyGroup per ID type,
attached by a PointerProperty in the group's own ``register`` classmethod and removed in
``unregister``.

Names here are a contract (docs/architecture.md, "Add-on property contract"): the node and OSL
builders, the exporter and the headless entry read them.

Colours are linear RGB (subtype COLOR, no gamma), as the formula works in linear light.
"""

import contextlib

import bpy
from bpy.props import (
    BoolProperty,
    CollectionProperty,
    EnumProperty,
    FloatProperty,
    FloatVectorProperty,
    IntProperty,
    PointerProperty,
    StringProperty,
)
from bpy.types import PropertyGroup

from blender_phong import material_defaults, variants

from .builders import build_study

# --- enum items: (identifier, UI name, description) -------------------------------------------

# Modes, backends, engines and specular models are named once, in blender_phong.variants.
SHADING_MODES = variants.enum_items(variants.MODES)
BACKENDS = variants.enum_items(variants.BACKENDS)
ENGINES = variants.enum_items(variants.ENGINES)

SPECULAR_MODELS = variants.enum_items(variants.SPECULAR_MODELS)

SLOT_LINKS = (
    ("OBJECT", "Object", "The slot's material was linked to the object"),
    ("DATA", "Data", "The slot's material was linked to the mesh data"),
)

# The material defaults are the evaluator's (blender_phong.material_defaults).
DEFAULT_AMBIENT = material_defaults.AMBIENT
DEFAULT_DIFFUSE = material_defaults.DIFFUSE
DEFAULT_SPECULAR = material_defaults.SPECULAR
DEFAULT_EXPONENT = material_defaults.EXPONENT


# --- update callbacks ---------------------------------------------------------------------------

#: Depth of :func:`deferred_rebuilds`: the material update callback does nothing while it is > 0.
_deferred = [0]


@contextlib.contextmanager
def deferred_rebuilds():
    """Change several study values without a rebuild after each one: the caller builds the
    materials once afterwards (``builders.build_study``), where an error is raised to it rather
    than printed by Blender's property-update machinery."""
    _deferred[0] += 1
    try:
        yield
    finally:
        _deferred[0] -= 1


def objects_using(material, scene):
    """The scene's mesh objects (and those its collection instances instance) with
    ``material`` in one of their slots, in name order."""
    from .instances import scene_objects
    found = []
    for ob in scene_objects(scene):
        if ob.type != "MESH":
            continue
        if any(slot.material == material for slot in ob.material_slots):
            found.append(ob)
    return sorted(found, key=lambda ob: ob.name)


def rebuild_material(material, scene):
    """Rebuild ``material``'s study node tree for every object of ``scene`` that uses it.

    Returns the number of objects rebuilt.
    """
    users = objects_using(material, scene)
    for ob in users:
        build_study(ob, material, scene)
    return len(users)


def _should_build(settings, context):
    if _deferred[0] or not settings.is_study or context is None or context.scene is None:
        return False
    # Without OSL there is nothing to build with: the material keeps its tree, the panels say
    # OSL is unavailable and a render is refused with the reason (study.check_render).
    return settings.backend != "OSL" or bpy.app.build_options.cycles_osl


def _material_update(self, context):
    if _should_build(self, context):
        rebuild_material(self.id_data, context.scene)


def _value_update(self, context):
    # k_a, k_d, k_s, p: set into the built tree's sockets (no rebuild, no OSL recompile) unless
    # the change alters what the tree holds (builders.values).
    if not _should_build(self, context):
        return
    from . import livelinks
    from .builders import values

    material, scene = self.id_data, context.scene
    if not values.set_values(material, objects_using(material, scene),
                             len(livelinks.study_lights(scene))):
        rebuild_material(material, scene)


def _light_structure_update(self, context):
    # Attenuation changes the shader's structure (a term appears or goes), so the study materials
    # lit by this light are rebuilt; c_l (Blender's colour and power) reaches them by drivers.
    if context is None or context.scene is None:
        return
    scene = context.scene
    for material in {slot.material for ob in scene.objects if ob.type == "MESH"
                     for slot in ob.material_slots}:
        if material is not None and material.phong_study.is_study:
            rebuild_material(material, scene)


# --- material -----------------------------------------------------------------------------------

class PHONG_MaterialSettings(PropertyGroup):
    """The lecture's material: k_a, k_d, k_s (linear RGB), exponent p, and how to shade."""

    is_study: BoolProperty(
        name="Study Material",
        description="This material is a Phong Study material built by the add-on",
        default=False,
    )
    source: PointerProperty(
        name="Source Material",
        description="The user's material this study material stands in for (None: empty slot)",
        type=bpy.types.Material,
    )
    ambient: FloatVectorProperty(
        name="Ambient k_a",
        description="Ambient coefficient k_a per light (linear RGB)",
        subtype="COLOR", size=3, min=0.0, soft_max=1.0,
        default=DEFAULT_AMBIENT, update=_value_update,
    )
    diffuse: FloatVectorProperty(
        name="Diffuse k_d",
        description="Diffuse coefficient k_d (linear RGB); taken from the original material's "
                    "base colour when the study is applied",
        subtype="COLOR", size=3, min=0.0, soft_max=1.0,
        default=DEFAULT_DIFFUSE, update=_value_update,
    )
    specular: FloatVectorProperty(
        name="Specular k_s",
        description="Specular coefficient k_s (linear RGB)",
        subtype="COLOR", size=3, min=0.0, soft_max=1.0,
        default=DEFAULT_SPECULAR, update=_value_update,
    )
    exponent: FloatProperty(
        name="Exponent p",
        description="Phong exponent p: larger gives a smaller, sharper highlight",
        min=0.0, max=1e6, soft_min=0.0, soft_max=1000.0,
        default=DEFAULT_EXPONENT, update=_value_update,
    )
    specular_model: EnumProperty(
        name="Highlight",
        description="How the specular term measures closeness to the mirror direction",
        items=SPECULAR_MODELS, default=material_defaults.SPECULAR_MODEL.upper(),
        update=_material_update,
    )
    shading_mode: EnumProperty(
        name="Shading Mode",
        description="Where the formula is evaluated",
        items=SHADING_MODES, default="PHONG", update=_material_update,
    )
    backend: EnumProperty(
        name="Backend",
        description="How the formula is built into the material",
        items=BACKENDS, default="NODES", update=_material_update,
    )
    light_set: StringProperty(
        name="Study Lights",
        description="The lights (name:type) this material's light blocks were built for; when "
                    "the scene's rendered lights differ, the material is rebuilt",
        default="",
    )

    @classmethod
    def register(cls):
        bpy.types.Material.phong_study = PointerProperty(
            name="Phong Study", description="Phong Study material settings", type=cls)

    @classmethod
    def unregister(cls):
        del bpy.types.Material.phong_study


# --- light --------------------------------------------------------------------------------------

class PHONG_LightSettings(PropertyGroup):
    """The study's optional attenuation of a light. Its c_l comes from Blender's own controls
    (Color, Temperature, Power or Strength, Exposure: ``livelinks.study_intensity``), so a
    saved study needs nothing of the extension's to render."""

    use_attenuation: BoolProperty(
        name="Attenuation",
        description="Divide the light by k_c + k_l·d + k_q·d² (d: distance to the light)",
        default=False, update=_light_structure_update,
    )
    attenuation: FloatVectorProperty(
        name="k_c, k_l, k_q",
        description="Constant, linear and quadratic attenuation coefficients",
        size=3, min=0.0, soft_max=10.0, default=(1.0, 0.0, 0.0),
        update=_light_structure_update,
    )

    @classmethod
    def register(cls):
        bpy.types.Light.phong_study = PointerProperty(
            name="Phong Study", description="Phong Study light settings", type=cls)

    @classmethod
    def unregister(cls):
        del bpy.types.Light.phong_study


# --- scene --------------------------------------------------------------------------------------

#: The study engines, in the order of ENGINES (the engine enum's values are these indices).
_ENGINE_NAMES = variants.ENGINE_NAMES


def _get_engine(self):
    # One engine, one truth: the study renders with the engine Blender renders with. When
    # Blender's is neither (Workbench, an add-on's), the study's own last choice stands.
    name = variants.engine_of(self.id_data.render.engine)
    if name is None:
        return self.get("engine", 0)
    return _ENGINE_NAMES.index(name)


def _set_engine(self, value):
    self["engine"] = value
    try:
        self.id_data.render.engine = variants.blender_engine_id(_ENGINE_NAMES[value],
                                                                bpy.app.version)
    except TypeError:  # the engine is not registered in this Blender (its add-on disabled)
        pass


class PHONG_SceneSettings(PropertyGroup):
    """Study render settings and the result of the last Verify."""

    engine: EnumProperty(
        name="Engine",
        description="The engine Blender renders with (Render Properties > Render Engine): "
                    "F12, the Rendered view and the study's renders all use it",
        items=ENGINES, get=_get_engine, set=_set_engine,
    )
    aa_samples: IntProperty(
        name="AA Samples",
        description="Anti-aliasing samples per pixel; 1 samples exactly at pixel centres",
        min=1, soft_max=64, default=1,
    )
    output_dir: StringProperty(
        name="Output Folder",
        description="Folder for study renders, scene files and reports ('//' is the .blend's "
                    "folder)",
        subtype="DIR_PATH", default="//phong_study/",
        # Blender 4.5+ marks a '//' path red ("not supported for this property") without it.
        options={"PATH_SUPPORTS_BLEND_RELATIVE"},
    )
    use_engine_tolerance: BoolProperty(
        name="Engine Tolerance",
        description="Use the engine's own tolerance (Cycles 1e-4, EEVEE 2e-3)",
        default=True,
    )
    tolerance: FloatProperty(
        name="Tolerance",
        description="Max abs error per channel for a pixel to count as matching the formula",
        min=0.0, soft_max=0.1, default=1e-4, precision=6,
    )
    reference_exr: BoolProperty(
        name="Reference EXR",
        description="Verify also writes the evaluator's float image with its ambient, diffuse "
                    "and specular layers, reference.exr, beside the PNGs (24 MB at 1920x1080)",
        default=False,
    )
    # The last run (Render Study, Render Comparison or Verify), shown in Last Result; written
    # only by last_result.record, which clears what the run before left.
    has_result: BoolProperty(name="Has Result", default=False,
                             description="A study run is recorded in Last Result")
    result_kind: StringProperty(name="Run", default="",
                                description="What the last run was: Render Study, Render "
                                            "Comparison or Verify")
    result_when: StringProperty(name="When", default="",
                                description="When the last run finished (local time)")
    result_key: StringProperty(name="Study Key", default="",
                               description="What the last run depended on (JSON), to tell "
                                           "when the scene, the mode or the study changed")
    render_path: StringProperty(name="Render", default="", subtype="FILE_PATH",
                                description="The last run's render")
    passed: BoolProperty(name="Passed", default=False,
                         description="The last Verify was within tolerance")
    max_error: FloatProperty(name="Max Error", default=0.0, precision=7,
                             description="Max abs error of the last Verify (non-edge pixels)")
    within_share: FloatProperty(name="Within Tolerance", default=0.0, min=0.0, max=1.0,
                                subtype="FACTOR",
                                description="Share of object pixels within tolerance")
    render_time: FloatProperty(name="Render Time", default=0.0, min=0.0, unit="TIME_ABSOLUTE",
                               description="Wall-clock time of the last study render (seconds)")
    report_path: StringProperty(name="Report", default="", subtype="FILE_PATH",
                                description="The last Verify's report")
    saved_view: StringProperty(name="Saved View Settings", default="",
                               description="The scene's own view settings (JSON), kept while "
                                           "the study shows the viewport in Standard")
    summary: StringProperty(name="Verdict", default="",
                            description="The last Verify's verdict in one line, with the reason "
                                        "when it failed")
    last_mode: StringProperty(name="Mode", default="",
                              description="Shading mode, backend and engine of the last run")
    comparison_path: StringProperty(name="Comparison", default="", subtype="FILE_PATH",
                                    description="The last comparison image")

    @classmethod
    def register(cls):
        bpy.types.Scene.phong_study = PointerProperty(
            name="Phong Study", description="Phong Study scene settings", type=cls)

    @classmethod
    def unregister(cls):
        del bpy.types.Scene.phong_study


def effective_tolerance(settings):
    """The max abs error Verify applies: the engine's own unless the user set one."""
    if not settings.use_engine_tolerance:
        return settings.tolerance
    from blender_phong import tolerances
    return tolerances.EEVEE_MAX_ABS if settings.engine == "EEVEE" else tolerances.CYCLES_MAX_ABS


# --- object -------------------------------------------------------------------------------------

class PHONG_OriginalSlot(PropertyGroup):
    """One material slot as it was before Apply, so Restore can put it back exactly."""

    slot_index: IntProperty(name="Slot", min=0)
    link: EnumProperty(name="Link", items=SLOT_LINKS, default="DATA")
    # Both materials of the slot: the object-level one and the mesh-level one. Apply only ever
    # changes the object level (switching the link to OBJECT), so meshes shared by other objects
    # are untouched; the data material is kept to tell whether the user changed it meanwhile.
    object_material: PointerProperty(name="Object Material", type=bpy.types.Material)
    data_material: PointerProperty(name="Data Material", type=bpy.types.Material)
    # Names survive the material's deletion, for the message Restore gives then.
    object_material_name: StringProperty(name="Object Material Name")
    data_material_name: StringProperty(name="Data Material Name")
    # A cheap fingerprint of the original material at Apply time, to say when it was edited.
    fingerprint: StringProperty(name="Fingerprint")
    study_material: PointerProperty(name="Study Material", type=bpy.types.Material)


class PHONG_ObjectSettings(PropertyGroup):
    """Whether the study is applied to this object, and what it replaced."""

    applied: BoolProperty(name="Study Applied", default=False,
                          description="The Phong Study material is applied to this object")
    originals: CollectionProperty(type=PHONG_OriginalSlot, name="Original Slots")
    #: Slots Apply had to add because the object had none (removed again by Restore).
    added_slots: IntProperty(name="Added Slots", default=0, min=0)
    #: Modifier names before Apply, one per line, so Restore removes only what Apply added.
    modifier_names: StringProperty(name="Modifiers Before Apply", default="")
    #: Whether the object had animation data before Apply (the builders' drivers may create it).
    had_animation_data: BoolProperty(name="Had Animation Data", default=False)

    @classmethod
    def register(cls):
        bpy.types.Object.phong_study = PointerProperty(
            name="Phong Study", description="Phong Study object state", type=cls)

    @classmethod
    def unregister(cls):
        del bpy.types.Object.phong_study


# --- window manager (not saved in files) -----------------------------------------------------

class PHONG_WindowSettings(PropertyGroup):
    """The long operation running now (Render Comparison, Verify...), for the progress bar."""

    task: StringProperty(name="Task", default="",
                         description="The Phong Study operation running now (empty: none)")
    step: StringProperty(name="Step", default="", description="What it is doing")
    progress: FloatProperty(name="Progress", default=0.0, min=0.0, max=1.0, subtype="FACTOR",
                            description="How far it is")
    notice: StringProperty(name="Notice", default="",
                           description="What the last operation that was cancelled said, "
                                       "shown under the buttons until the next one starts")

    @classmethod
    def register(cls):
        bpy.types.WindowManager.phong_study = PointerProperty(
            name="Phong Study", description="Phong Study progress", type=cls)

    @classmethod
    def unregister(cls):
        del bpy.types.WindowManager.phong_study


# Registration order: nested groups before the groups that hold them.
classes = (
    PHONG_WindowSettings,
    PHONG_MaterialSettings,
    PHONG_LightSettings,
    PHONG_SceneSettings,
    PHONG_OriginalSlot,
    PHONG_ObjectSettings,
)


# Blender's own helper: registers ``classes`` in order, unregisters them in reverse.
register, unregister = bpy.utils.register_classes_factory(classes)
