"""The one table between Blender's data and the evaluator's scene (``blender_phong.scene``):
which Blender property holds which scene field, read by ``export`` (Blender → scene) and
written by ``scene_import`` (scene → Blender). Plain names, no bpy: a field added here is
exported and imported alike.
"""

#: Camera fields held by the camera data under the same name.
CAMERA_DATA = ("type", "lens", "sensor_width", "sensor_height", "sensor_fit", "shift_x",
               "shift_y", "ortho_scale", "clip_start", "clip_end")

#: Camera fields held by ``scene.render`` under the same name.
CAMERA_RENDER = ("resolution_x", "resolution_y", "resolution_percentage", "pixel_aspect_x",
                 "pixel_aspect_y")

#: scene.Material field → material.phong_study property: the coefficients (linear RGB) and p.
MATERIAL_VALUES = {"ambient": "ambient", "diffuse": "diffuse", "specular": "specular",
                   "exponent": "exponent"}

#: scene.Material field → material.phong_study enum property: the scene spells the choice in
#: lower case (``variants``' names), Blender's enum in upper case (their identifiers).
MATERIAL_CHOICES = {"specular_model": "specular_model", "shading": "shading_mode"}


def light_attenuation(light_data):
    """A light's (k_c, k_l, k_q) when it uses the study's attenuation, else None (a SUN never
    does): ``light.data.phong_study``'s ``use_attenuation`` and ``attenuation``."""
    if light_data.type == "SUN":
        return None
    settings = getattr(light_data, "phong_study", None)
    if settings is None or not settings.use_attenuation:
        return None
    return tuple(float(x) for x in settings.attenuation)


def set_light_attenuation(light_data, attenuation):
    """``light.data.phong_study`` from a ``scene.Light``'s attenuation (None: left off, and
    untouched: its update callback rebuilds the scene's study materials)."""
    if attenuation is not None:
        light_data.phong_study.use_attenuation = True
        light_data.phong_study.attenuation = tuple(map(float, attenuation))


def camera_fields(data, render):
    """dict field → value of a ``scene.Camera`` from Blender's camera data and render
    settings."""
    fields = {f: getattr(data, f) for f in CAMERA_DATA}
    fields.update({f: getattr(render, f) for f in CAMERA_RENDER})
    return fields


def set_camera_fields(data, render, camera):
    """Blender's camera data and render settings from a ``scene.Camera``."""
    for f in CAMERA_DATA:
        setattr(data, f, getattr(camera, f))
    for f in CAMERA_RENDER:
        setattr(render, f, getattr(camera, f))


def material_fields(settings):
    """dict field → value of a ``scene.Material`` from ``material.phong_study``."""
    fields = {f: (tuple(float(x) for x in getattr(settings, p)) if f != "exponent"
                  else float(getattr(settings, p))) for f, p in MATERIAL_VALUES.items()}
    fields.update({f: getattr(settings, p).lower() for f, p in MATERIAL_CHOICES.items()})
    return fields


def set_material_fields(settings, material):
    """``material.phong_study`` from a ``scene.Material`` (values first, then the choices)."""
    for f, p in MATERIAL_VALUES.items():
        value = getattr(material, f)
        setattr(settings, p, float(value) if f == "exponent" else tuple(map(float, value)))
    for f, p in MATERIAL_CHOICES.items():
        setattr(settings, p, getattr(material, f).upper())
