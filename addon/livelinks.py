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


def study_lights(scene):
    """The scene's visible lights of a supported type, in a stable (name) order."""
    lights = [
        ob
        for ob in scene.objects
        if ob.type == "LIGHT" and ob.data.type in SUPPORTED_LIGHT_TYPES and not ob.hide_render
    ]
    return sorted(lights, key=lambda ob: ob.name)


def unsupported_lights(scene):
    """Visible lights the study cannot use (e.g. AREA), for a clear message."""
    return [
        ob
        for ob in scene.objects
        if ob.type == "LIGHT" and ob.data.type not in SUPPORTED_LIGHT_TYPES and not ob.hide_render
    ]


def _single_var_driver(owner, data_path, index):
    fcurve = owner.driver_add(data_path, index) if index >= 0 else owner.driver_add(data_path)
    driver = fcurve.driver
    driver.type = "SUM"
    while driver.variables:
        driver.variables.remove(driver.variables[0])
    # A driver fcurve may carry a default generator modifier; it is the identity, keep it.
    return driver.variables.new()


def drive_from_transform(owner, data_path, index, obj, transform_type, space="WORLD_SPACE",
                         rotation_mode="AUTO"):
    """Drive ``owner.data_path[index]`` by one transform channel of ``obj``.

    transform_type : 'LOC_X'..'LOC_Z', 'ROT_X'..'ROT_Z' (radians), 'SCALE_X'..
    """
    var = _single_var_driver(owner, data_path, index)
    var.type = "TRANSFORMS"
    target = var.targets[0]
    target.id = obj
    target.transform_type = transform_type
    target.transform_space = space
    target.rotation_mode = rotation_mode
    return var


def drive_from_property(owner, data_path, index, id_type, id_block, prop_path):
    """Drive ``owner.data_path[index]`` by ``id_block.prop_path`` (e.g. a light's ``color[0]``)."""
    var = _single_var_driver(owner, data_path, index)
    var.type = "SINGLE_PROP"
    target = var.targets[0]
    target.id_type = id_type
    target.id = id_block
    target.data_path = prop_path
    return var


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
