"""Which lights the study uses, what c_l each gives, and the live links from them into node
sockets: drivers Blender evaluates in C, without Python.

**Blender's own light controls drive the study.** c_l, the lecture's RGB light colour, is
(docs/gui.md, "The light's c_l")

    c_l = Color × Temperature colour × Power · 2^Exposure / U,  U = 4π² (point, Power in W)
                                                                U = π   (sun, Strength in W/m²)

U is chosen so that the study's diffuse term k_d c_l (n·L) is what Cycles itself shows for a
white Lambertian surface of albedo k_d: a sun of strength S gives irradiance S (n·L) and
radiance k_d S (n·L) / π everywhere; a point light of power P at distance d gives
k_d P (n·L) / (4π² d²), which the study's light (it does not fall off unless its attenuation
is on) matches at d = 1. :func:`study_intensity` is the one home of this mapping: the export
(the scene file's ``intensity``), the drivers (their expression is built from ``U``),
``scene_import`` (its inverse, :func:`set_study_intensity`) and preflight read it.

**The drivers** are SUM drivers of one variable (transforms) or *simple expressions*
(``driver.is_simple_expression``: products, ``pow``): Blender evaluates both natively, so a
saved study renders the same picture in a Blender without the extension and with Python
auto-execution off, and disabling the extension never leaves a driver reading a property
that is gone (the study reads no property of its own at render time).

**Which lights**: point and sun lights that render in the study's view layer, as the render
depsgraph Blender hands a render engine has them (:func:`rendered_lights`, through
``visibility``'s probe: the same answer as for objects, no copy of Blender's rules). The set is
followed live:
:func:`.livesync.sync_study_lights` (run by Blender's handlers) rebuilds a study material
whose light blocks no longer match the scene's lights.
"""

import math

import bpy

#: Light types the study materials are lit by. AREA has no single point or direction for the
#: formula. SPOT is not built into the materials: the lecture's model has no cone, and the
#: evaluator's spot cone (blender_phong.lighting, for scene files that hold one) has no
#: counterpart in the node or OSL builders, so a study refuses spot lights by name.
SUPPORTED_LIGHT_TYPES = ("POINT", "SUN")

#: U in c_l = Color × Power · 2^Exposure / U (module docstring): Blender's light units per unit
#: of the lecture's c_l.
LIGHT_UNITS = {"POINT": 4.0 * math.pi ** 2, "SUN": math.pi}

#: The light fields the study follows, with how (the RNA identifiers of Blender 4.5 and 5.x).
#: The object's world matrix (location; a sun's rotation) is followed too.
FOLLOWED_LIGHT_FIELDS = {
    "color": "c_l's colour",
    "energy": "c_l's scale: Power (W) / 4π² for a point light, Strength (W/m²) / π for a sun",
    "exposure": "c_l's scale × 2^exposure, as Blender scales the power",
    "use_temperature": "c_l's colour × the temperature colour (white when off)",
    "temperature": "c_l's colour × the blackbody colour Blender gives (temperature_color)",
    "type": "the light block: point (position) or sun (direction); spot and area refused",
}

#: The light fields the study does not follow, each with the reason (docs/gui.md lists them;
#: tests/blender/test_light_fields.py checks that every field Blender offers is in one of
#: the two tables).
IGNORED_LIGHT_FIELDS = {
    "shadow_soft_size": "a light's radius: the lecture's point light is a point (and the "
                        "study casts no shadows)",
    "use_soft_falloff": "softens a sized light near surfaces; the study's light is a point",
    "normalize": "divides power by the light's size; the study's light has no size",
    "angle": "a sun's angular diameter, for soft shadows; the study casts no shadows",
    "use_shadow": "the lecture's local model casts no shadows",
    "shadow_buffer_clip_start": "EEVEE shadow maps; the study casts no shadows",
    "shadow_filter_radius": "EEVEE shadow filtering; the study casts no shadows",
    "shadow_maximum_resolution": "EEVEE shadow maps; the study casts no shadows",
    "use_absolute_resolution": "EEVEE shadow maps; the study casts no shadows",
    "use_shadow_jitter": "EEVEE soft shadows; the study casts no shadows",
    "shadow_jitter_overblur": "EEVEE soft shadows; the study casts no shadows",
    "shadow_cascade_max_distance": "EEVEE sun shadow cascades; the study casts no shadows",
    "shadow_cascade_count": "EEVEE sun shadow cascades; the study casts no shadows",
    "shadow_cascade_exponent": "EEVEE sun shadow cascades; the study casts no shadows",
    "shadow_cascade_fade": "EEVEE sun shadow cascades; the study casts no shadows",
    "diffuse_factor": "Blender's per-light diffuse multiplier for its own shaders; the "
                      "lecture's c_l is one colour for all three terms (set k_d instead)",
    "specular_factor": "Blender's per-light specular multiplier for its own shaders; the "
                       "lecture's c_l is one colour for all three terms (set k_s instead)",
    "transmission_factor": "light through transmissive surfaces; the study has none",
    "volume_factor": "light in volumes; the study has no volumes",
    "use_custom_distance": "EEVEE's influence cut-off; the formula sums every light at any "
                           "distance",
    "cutoff_distance": "EEVEE's influence cut-off; the formula sums every light at any distance",
    "use_nodes": "a light's own shader nodes (Cycles); the study's c_l is a colour",
    "node_tree": "a light's own shader nodes (Cycles); the study's c_l is a colour",
    "cycles.max_bounces": "indirect light; the study's render has no bounces",
    "cycles.use_multiple_importance_sampling": "a Cycles sampling choice; the study's "
                                               "materials are emission only, lights unsampled",
    "cycles.is_portal": "an area-light setting; the study uses point and sun lights",
    "cycles.is_caustics_light": "caustics; the study's render has no bounces",
}


# --- c_l from Blender's light controls ----------------------------------------------------------

def study_intensity(light_data):
    """c_l's scale from Blender's controls: Power (point, W) or Strength (sun, W/m²) times
    2^Exposure, over ``LIGHT_UNITS`` (module docstring). A float, as Blender stores it."""
    exposure = float(getattr(light_data, "exposure", 0.0))
    return float(light_data.energy) * 2.0 ** exposure / LIGHT_UNITS[light_data.type]


def study_color(light_data):
    """c_l's colour: Color × the temperature colour (Blender's blackbody colour when Temperature
    is on, white when it is off), linear RGB, as Blender lights its own shaders."""
    temperature = getattr(light_data, "temperature_color", (1.0, 1.0, 1.0))
    return tuple(float(c) * float(t) for c, t in zip(light_data.color, temperature))


def set_study_intensity(light_data, intensity):
    """Set the light's Power (Strength) so that its c_l scale is ``intensity`` at its current
    Exposure: the inverse of :func:`study_intensity` (scene files, demos, tests)."""
    exposure = float(getattr(light_data, "exposure", 0.0))
    light_data.energy = float(intensity) * LIGHT_UNITS[light_data.type] / 2.0 ** exposure


# --- which lights -------------------------------------------------------------------------------

def lights_of(drawn):
    """The light objects among ``drawn`` (``visibility.Shown.lights``: the lights a render
    has) that the formula sums over: drawn as themselves (an instanced light is refused:
    :func:`instanced_light_errors`), of a supported type, in name order."""
    return sorted((d.object for d in drawn
                   if not d.is_instance and d.object.data.type in SUPPORTED_LIGHT_TYPES),
                  key=lambda ob: ob.name)


def scene_light_objects(scene):
    """Every light object of the scene, rendered or not, with the collections it is in:
    [(object, its collections)], from a walk over the scene's objects (what
    :func:`light_inputs` reads; which of them render is the probe's answer)."""
    return [(ob, tuple(ob.users_collection)) for ob in scene.objects if ob.type == "LIGHT"]


def _layer_flags(layer_collection):
    return (layer_collection.name, layer_collection.exclude,
            tuple(_layer_flags(child) for child in layer_collection.children))


def light_inputs(scene, candidates=None):
    """What the set of lights a render has can depend on, as plain values: the scene's light
    objects (name, type, own render flag, collections), every collection's render flag and
    children, each view layer's use and exclusions, which layer renders, the instancers. Only
    ever compared with an earlier value, never interpreted: which lights render is the render
    depsgraph's answer (:func:`rendered_lights`); a change here is when to ask it again.
    ``candidates``: :func:`scene_light_objects` if known (spares the walk)."""
    from . import visibility
    candidates = scene_light_objects(scene) if candidates is None else candidates
    # the pointer too: a scene rebuilt with the same names (a script, a batch of studies) has
    # new light objects, and the remembered ones are gone
    lights = tuple((ob.name, ob.as_pointer(), ob.data.type, ob.hide_render,
                    tuple(c.name for c in users)) for ob, users in candidates)
    collections = tuple((c.name, c.hide_render, tuple(ch.name for ch in c.children))
                        for c in bpy.data.collections)
    layers = tuple((vl.name, vl.use, _layer_flags(vl.layer_collection))
                   for vl in scene.view_layers)
    return (lights, collections, layers, scene.render.use_single_layer,
            visibility.render_layer(scene).name, len(bpy.data.objects))


#: scene name → (light_inputs, lights, light instancers' refusals): the last probe's answer.
#: Python references to Blender data do not survive undo or a file load: :func:`forget`.
_ANSWERS = {}


def forget():
    """Drop the remembered answers (undo, redo, file load)."""
    _ANSWERS.clear()


def rendered_lights(scene, candidates=None):
    """(lights, refusals): the light objects a final render of ``scene`` has, drawn as
    themselves, in name order, and one refusal per object that instances lights — the render
    depsgraph's own list (``visibility.rendered_lights``: the view layer's exclusions, every
    collection level, ``hide_render``, the layer that renders), the one answer export,
    preflight, the builders, the live links and the panels use. Asked again only when
    :func:`light_inputs` changed; while a probe runs (a probe cannot nest) the last answer."""
    from . import visibility
    key = light_inputs(scene, candidates)
    known = _ANSWERS.get(scene.name)
    if known is not None and not _alive(known[1]):
        known = None  # a remembered light was removed (memory may be reused: not only the key)
        _ANSWERS.pop(scene.name, None)
    if known is not None and (known[0] == key or visibility.probing()):
        return known[1], known[2]
    if visibility.probing():
        return [], []
    try:
        drawn = visibility.rendered_lights(scene)
    except RuntimeError:  # Blender cannot render the scene now: the last answer, if any
        return (known[1], known[2]) if known is not None else ([], [])
    lights = sorted((d.object for d in drawn if not d.is_instance), key=lambda ob: ob.name)
    answer = (lights, instanced_light_errors(drawn))
    _ANSWERS[scene.name] = (key, *answer)
    return answer


def _alive(objects):
    try:
        return all(ob.name is not None for ob in objects)
    except ReferenceError:
        return False


def known_lights(scene):
    """The lights of the last :func:`rendered_lights` answer for ``scene`` (what a panel
    shows: it cannot start a probe render), or None before the first."""
    known = _ANSWERS.get(scene.name)
    try:
        return None if known is None else [ob for ob in known[1] if ob.name]
    except ReferenceError:  # a light deleted since: the next study call asks again
        return None


def study_lights(scene, candidates=None):
    """The scene's rendered lights of a supported type (:func:`rendered_lights`): the lights
    the formula sums over, in name order (``candidates`` as for :func:`light_inputs`)."""
    return [ob for ob in rendered_lights(scene, candidates)[0]
            if ob.data.type in SUPPORTED_LIGHT_TYPES]


def unsupported_lights(scene):
    """Rendered lights the study cannot use (spot, area), for a clear message."""
    return [ob for ob in rendered_lights(scene)[0] if ob.data.type not in SUPPORTED_LIGHT_TYPES]


def light_linking_error(ob):
    """Why light ``ob``'s light linking cannot be studied, or None.

    Light linking (Object › Light Linking) lights only the objects of a receiver collection.
    The lecture's Σ over lights is the same set of lights at every point, and following
    per-object light sets would need them in the scene format, the evaluator and both
    backends: the study refuses a light with receivers by name. A blocker collection (shadow
    linking) is ignored: the study casts no shadows.
    """
    linking = getattr(ob, "light_linking", None)
    receivers = getattr(linking, "receiver_collection", None)
    if receivers is None:
        return None
    return (f"Light '{ob.name}' lights only the collection '{receivers.name}' (Light Linking): "
            "the study lights every object with every light, so clear its Light Linking "
            "receiver collection (Object Properties › Shading › Light Linking) or disable the "
            "light in renders")


def instanced_light_errors(drawn):
    """One refusal per object that instances lights in the render (``drawn``: a
    ``visibility.Shown``'s ``lights``; a collection instance holding a lamp, geometry-nodes
    instances of a light): Blender lights its own render with them, but the study's light
    blocks are the scene's own light objects, one block each, and an instance has no object of
    its own to drive one from."""
    found = {}
    for d in drawn:
        if d.is_instance and d.parent.name not in found:
            found[d.parent.name] = (
                f"'{d.parent.name}' instances the light '{d.object.name}' in renders, "
                "which the study cannot drive (it lights with the scene's own light objects): "
                "make the instances real (Object › Apply › Make Instances Real), or disable "
                f"'{d.parent.name}' in renders")
    return [found[name] for name in sorted(found)]


def light_signature(lights):
    """A string naming ``lights`` (name and type, in order): what a study material's light
    blocks were built for (``material.phong_study.light_set``)."""
    return "|".join(f"{ob.name}:{ob.data.type}" for ob in lights)


# --- drivers ------------------------------------------------------------------------------------

def _driver(owner, data_path, index, kind, variables, expression=""):
    """A driver on ``owner.data_path[index]`` (``index`` −1: the whole property) of type
    ``kind`` ('SUM', or 'SCRIPTED' with a simple ``expression``) with ``variables``: a list of
    (name, var_type, target attributes in order; a SINGLE_PROP target needs its ``id_type``
    before its ``id``). Returns the driver."""
    fcurve = owner.driver_add(data_path, index) if index >= 0 else owner.driver_add(data_path)
    driver = fcurve.driver
    driver.type = kind
    while driver.variables:
        driver.variables.remove(driver.variables[0])
    # A driver fcurve may carry a default generator modifier; it is the identity, keep it.
    for name, var_type, target in variables:
        var = driver.variables.new()
        var.name = name
        var.type = var_type
        for key, value in target.items():
            setattr(var.targets[0], key, value)
    if kind == "SCRIPTED":
        driver.expression = expression
        # Blender evaluates a simple expression natively (no Python, auto-execution off too);
        # anything else would need Python, which a saved study must not.
        assert driver.is_simple_expression, expression
    return driver


def _light_prop(name, light_data, path):
    return (name, "SINGLE_PROP", {"id_type": "LIGHT", "id": light_data, "data_path": path})


def drive_from_transform(owner, data_path, index, obj, transform_type, space="WORLD_SPACE",
                         rotation_mode="AUTO"):
    """Drive ``owner.data_path[index]`` by one transform channel of ``obj``.

    transform_type : 'LOC_X'..'LOC_Z', 'ROT_X'..'ROT_Z' (radians), 'SCALE_X'..
    """
    return _driver(owner, data_path, index, "SUM",
                   [("var", "TRANSFORMS", {"id": obj, "transform_type": transform_type,
                                           "transform_space": space,
                                           "rotation_mode": rotation_mode})])


def drive_location(owner, data_path, obj):
    """A 3-vector socket follows ``obj``'s world location."""
    for i, axis in enumerate("XYZ"):
        drive_from_transform(owner, data_path, i, obj, f"LOC_{axis}")


def drive_rotation_euler(owner, data_path, obj):
    """A 3-vector socket follows ``obj``'s world rotation as XYZ Euler angles (radians)."""
    for i, axis in enumerate("XYZ"):
        drive_from_transform(owner, data_path, i, obj, f"ROT_{axis}", rotation_mode="XYZ")


def drive_light_color(owner, data_path, light_obj):
    """A colour socket (3 or 4 channels) follows c_l's colour, :func:`study_color`."""
    data = light_obj.data
    for i in range(3):
        _driver(owner, data_path, i, "SCRIPTED",
                [_light_prop("color", data, f"color[{i}]"),
                 _light_prop("temperature", data, f"temperature_color[{i}]")],
                "color * temperature")


def intensity_expression(light_type):
    """The driver expression of c_l's scale, :func:`study_intensity` (variables ``energy``,
    ``exposure``)."""
    return f"energy * pow(2, exposure) / {LIGHT_UNITS[light_type]!r}"


def drive_light_intensity(owner, data_path, light_obj):
    """A float socket follows c_l's scale, :func:`study_intensity`."""
    data = light_obj.data
    _driver(owner, data_path, -1, "SCRIPTED",
            [_light_prop("energy", data, "energy"), _light_prop("exposure", data, "exposure")],
            intensity_expression(data.type))


def remove_drivers(id_block):
    """Remove every driver of ``id_block`` (a material's node tree, an object's modifiers)."""
    anim = getattr(id_block, "animation_data", None)
    if anim is None:
        return
    for fcurve in list(anim.drivers):
        anim.drivers.remove(fcurve)


def revalidate_drivers(id_block):
    """Clear Blender's "invalid" flag on ``id_block``'s drivers, so they are evaluated again.

    Blender flags a driver invalid when one evaluation fails (a target property that is gone,
    as a study built by an older version, which read the extension's own property, met when
    the extension was off) and skips it from then on. Returns how many were flagged."""
    anim = getattr(id_block, "animation_data", None)
    flagged = 0
    for fcurve in (anim.drivers if anim is not None else ()):
        if not fcurve.driver.is_valid:
            fcurve.driver.is_valid = True
            flagged += 1
    return flagged
