"""Live links from scene data (lights) into node sockets, as drivers without Python expressions.

Why drivers of type SUM with one variable: they are evaluated by Blender's C code, so a saved
.blend keeps updating when it is opened with Python auto-execution disabled, and they were
measured to update between two headless renders as a light moved.
"""


#: Light types the study materials are lit by. AREA has no single point or direction for the
#: formula. SPOT is not built into the materials: the lecture's model has no cone, and the
#: evaluator's spot cone (blender_phong.lighting, for scene files that hold one) has no
#: counterpart in the node or OSL builders, so a study refuses spot lights by name.
SUPPORTED_LIGHT_TYPES = ("POINT", "SUN")


def _rendered_lights(scene):
    """The scene's lights visible in renders, in a stable (name) order."""
    return sorted((ob for ob in scene.objects if ob.type == "LIGHT" and not ob.hide_render),
                  key=lambda ob: ob.name)


def study_lights(scene):
    """The scene's visible lights of a supported type: the lights the formula sums over."""
    return [ob for ob in _rendered_lights(scene) if ob.data.type in SUPPORTED_LIGHT_TYPES]


def unsupported_lights(scene):
    """Visible lights the study cannot use (spot, area), for a clear message."""
    return [ob for ob in _rendered_lights(scene) if ob.data.type not in SUPPORTED_LIGHT_TYPES]


def _single_var_driver(owner, data_path, index, var_type, target):
    """A SUM driver on ``owner.data_path[index]`` (``index`` −1: the whole property) with one
    variable of ``var_type`` whose target gets the ``target`` attributes, in order (a
    SINGLE_PROP target needs its ``id_type`` before its ``id``). Returns the variable."""
    fcurve = owner.driver_add(data_path, index) if index >= 0 else owner.driver_add(data_path)
    driver = fcurve.driver
    driver.type = "SUM"
    while driver.variables:
        driver.variables.remove(driver.variables[0])
    # A driver fcurve may carry a default generator modifier; it is the identity, keep it.
    var = driver.variables.new()
    var.type = var_type
    for key, value in target.items():
        setattr(var.targets[0], key, value)
    return var


def drive_from_transform(owner, data_path, index, obj, transform_type, space="WORLD_SPACE",
                         rotation_mode="AUTO"):
    """Drive ``owner.data_path[index]`` by one transform channel of ``obj``.

    transform_type : 'LOC_X'..'LOC_Z', 'ROT_X'..'ROT_Z' (radians), 'SCALE_X'..
    """
    return _single_var_driver(owner, data_path, index, "TRANSFORMS",
                              {"id": obj, "transform_type": transform_type,
                               "transform_space": space, "rotation_mode": rotation_mode})


def drive_from_property(owner, data_path, index, id_type, id_block, prop_path):
    """Drive ``owner.data_path[index]`` by ``id_block.prop_path`` (e.g. a light's ``color[0]``)."""
    return _single_var_driver(owner, data_path, index, "SINGLE_PROP",
                              {"id_type": id_type, "id": id_block, "data_path": prop_path})


def drive_location(owner, data_path, obj):
    """A 3-vector socket follows ``obj``'s world location."""
    for i, axis in enumerate("XYZ"):
        drive_from_transform(owner, data_path, i, obj, f"LOC_{axis}")


def drive_rotation_euler(owner, data_path, obj):
    """A 3-vector socket follows ``obj``'s world rotation as XYZ Euler angles (radians)."""
    for i, axis in enumerate("XYZ"):
        drive_from_transform(owner, data_path, i, obj, f"ROT_{axis}", rotation_mode="XYZ")


def drive_light_color(owner, data_path, light_obj):
    """A colour socket (3 or 4 channels) follows the light's colour (linear RGB)."""
    for i in range(3):
        drive_from_property(owner, data_path, i, "LIGHT", light_obj.data, f"color[{i}]")


def drive_light_intensity(owner, data_path, light_obj):
    """A float socket follows the light's study intensity (``light.phong_study.intensity``)."""
    drive_from_property(owner, data_path, -1, "LIGHT", light_obj.data, "phong_study.intensity")


def remove_drivers(id_block):
    """Remove every driver of ``id_block`` (a material's node tree, an object's modifiers)."""
    anim = getattr(id_block, "animation_data", None)
    if anim is None:
        return
    for fcurve in list(anim.drivers):
        anim.drivers.remove(fcurve)
