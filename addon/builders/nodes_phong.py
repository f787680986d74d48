"""Per-pixel (Phong) shading with nodes: the formula evaluated at every shading point.

The material tree holds a Geometry node (world Position, Incoming = e, Backfacing, True Normal)
and one node group per light ("light block"). Incoming is the unit vector towards the camera
(the camera's +Z for an orthographic camera), as docs/scene-format.md asks of the phong mode.

The shading normal is not Geometry › Normal: Cycles 5.x keeps its interpolated N at reduced
precision (measured on 5.3.0: up to 3.3e-5 off, against 1.4e-7 in 4.5). The object's "Phong
Study" modifier stores the unit world corner normals ((M⁻¹)ᵀ n, normalised) as a float32 CORNER
attribute instead, which both engines interpolate exactly with the triangle's barycentrics; here
it is renormalised, flipped towards the viewer on back faces (as Cycles and EEVEE flip N) and
replaced by the true normal where it interpolates to zero (as Cycles falls back to Ng).

Live data: the light's world location, world rotation (Euler XYZ), and c_l's colour and scale
(from Blender's Color, Temperature, Power and Exposure) reach the group node's inputs through
drivers Blender evaluates without Python (livelinks), so moving, recolouring or dimming a light
needs no rebuild and works with Python auto-execution disabled and without the extension.
Material coefficients and the exponent are socket values inside the group, tagged for
``builders.values``: editing one sets them in place; a coefficient reaching or leaving zero
re-runs the builder (property update callbacks), which is how a zero coefficient drops its
nodes. Attenuation is a constant: changing it rebuilds.
"""

import bpy

from .. import livelinks
from . import common

GROUP_PREFIX = "Phong Study Light"


def group_name(material, light_obj):
    return f"{GROUP_PREFIX} · {material.name} · {light_obj.name}"


def _remove_old_groups(material):
    prefix = f"{GROUP_PREFIX} · {material.name} · "
    for ng in list(bpy.data.node_groups):
        if ng.name.startswith(prefix) and ng.bl_idname == "ShaderNodeTree":
            bpy.data.node_groups.remove(ng)


def _interface_input(tree, name, socket_type, default=None):
    sock = tree.interface.new_socket(name, in_out="INPUT", socket_type=socket_type)
    if default is not None:
        sock.default_value = default
    return sock


def build_light_group(material, light_obj, terms):
    """The shader node group for one light: inputs Position, Normal, Incoming and the live light
    data; outputs one colour per present term. Returns the group (a ShaderNodeTree)."""
    settings = material.phong_study
    ltype = light_obj.data.type
    tree = bpy.data.node_groups.new(group_name(material, light_obj), "ShaderNodeTree")
    _interface_input(tree, "Position", "NodeSocketVector")
    _interface_input(tree, "Normal", "NodeSocketVector")
    _interface_input(tree, "Incoming", "NodeSocketVector")
    if ltype == "POINT":
        _interface_input(tree, "Light Location", "NodeSocketVector")
    else:
        _interface_input(tree, "Light Rotation", "NodeSocketVector")
    _interface_input(tree, "Light Color", "NodeSocketColor", (1.0, 1.0, 1.0, 1.0))
    _interface_input(tree, "Intensity", "NodeSocketFloat", 1.0)
    for term in terms:
        tree.interface.new_socket(term.capitalize(), in_out="OUTPUT",
                                  socket_type="NodeSocketColor")

    g = common.Graph(tree)
    gin = tree.nodes.new("NodeGroupInput")
    g.place(gin, 0)
    ins = gin.outputs
    N = g.vmath("NORMALIZE", ins["Normal"], label="n")
    radiance = g.vmath("SCALE", ins["Light Color"], scale=ins["Intensity"], label="c_l")
    light = {"type": ltype, "radiance": radiance,
             "attenuation": common.light_attenuation(light_obj.data)}
    if ltype == "POINT":
        light["position"] = ins["Light Location"]
    else:
        # A sun: its world +Z axis = its world rotation applied to (0, 0, 1).
        rot = g.node("ShaderNodeVectorRotate", (ins["Light Rotation"],), label="+Z axis",
                     rotation_type="EULER_XYZ")
        rot.inputs["Vector"].default_value = (0.0, 0.0, 1.0)
        rot.inputs["Center"].default_value = (0.0, 0.0, 0.0)
        tree.links.new(ins["Light Rotation"], rot.inputs["Rotation"])
        light["axis"] = rot.outputs["Vector"]
    out = common.light_terms(g, ins["Position"], N, ins["Incoming"], light,
                             common.material_coefficients(settings), terms,
                             settings.specular_model, settings.exponent, material.name)
    gout = tree.nodes.new("NodeGroupOutput")
    g.place(gout, max(g._depth.values()) + 1)
    for term in terms:
        tree.links.new(out[term], gout.inputs[term.capitalize()])
    return tree


def _drive_group_inputs(node, light_obj):
    ins = node.inputs
    if light_obj.data.type == "POINT":
        livelinks.drive_location(ins["Light Location"], "default_value", light_obj)
    else:
        livelinks.drive_rotation_euler(ins["Light Rotation"], "default_value", light_obj)
    livelinks.drive_light_color(ins["Light Color"], "default_value", light_obj)
    livelinks.drive_light_intensity(ins["Intensity"], "default_value", light_obj)


def shading_normal(g, geo):
    """The per-pixel unit world normal from the modifier's corner-normal attribute.

    g : common.Graph on the material tree; geo : its Geometry node.
    Returns a vector socket: normalise(n) with n the interpolated world corner normal, times −1
    on back faces; the (already viewer-facing) True Normal where n is zero.
    """
    attr = g.node("ShaderNodeAttribute", label="world corner normal (modifier)")
    attr.attribute_type = "GEOMETRY"
    attr.attribute_name = common.NORMAL_ATTRIBUTE
    world = attr.outputs["Vector"]
    n = g.vmath("NORMALIZE", world, label="n")
    side = g.math("MULTIPLY_ADD", geo.outputs["Backfacing"], -2.0, label="±1 (back face: −1)")
    side.node.inputs[2].default_value = 1.0
    n = g.vmath("SCALE", n, scale=side, label="n towards the viewer")
    zero = g.math("LESS_THAN", g.vmath("LENGTH", world), common.ZERO_NORMAL_LENGTH,
                  label="n = 0")
    fallback = g.vmath("SCALE", geo.outputs["True Normal"], scale=zero, label="Ng where n = 0")
    return g.vmath("ADD", n, fallback, label="shading normal")


def build(obj, material, scene, lights):
    """(Re)build ``material`` as per-pixel Phong lit by ``lights`` (study light objects).
    Returns the material's node tree."""
    _remove_old_groups(material)
    terms = common.present_terms(material.phong_study, len(lights))
    tree = common.new_material_tree(material)
    g = common.Graph(tree)
    geo = g.node("ShaderNodeNewGeometry", label="world P, e")
    per_term = {t: [] for t in terms}
    if terms:
        N = shading_normal(g, geo)
        for light_obj in lights:
            group = build_light_group(material, light_obj, terms)
            node = g.node("ShaderNodeGroup", (geo.outputs[0],), label=light_obj.name)
            node.node_tree = group
            node.name = f"Light {light_obj.name}"
            tree.links.new(geo.outputs["Position"], node.inputs["Position"])
            tree.links.new(N, node.inputs["Normal"])
            tree.links.new(geo.outputs["Incoming"], node.inputs["Incoming"])
            _drive_group_inputs(node, light_obj)
            for term in terms:
                per_term[term].append(node.outputs[term.capitalize()])
    sums = {t: g.add_all(per_term[t], label=f"Σ {t}") for t in terms}
    common.shader_outputs(g, sums)
    return tree
