"""The "Phong Study" Geometry Nodes modifier: the formula evaluated once per triangle (flat) or
once per face corner (Gouraud), stored as FLOAT_COLOR attributes for the shader to show.

Where each quantity comes from (all world space, as docs/scene-format.md requires):
- positions: Position through Self Object's transform M (on the FACE domain Position is the
  mean of the triangle's three vertices, i.e. its centroid, and M is affine so the order of
  averaging and transforming does not matter);
- normals: Normal through the normal matrix (M⁻¹)ᵀ, then normalised. On the FACE domain Normal
  is the object-space face normal (for a triangle the normalised cross product of its edges);
  on the CORNER domain it is the corner normal (sharp edges and custom normals included, the
  same values the export reads from ``mesh.corner_normals``);
- camera: Active Camera's location (PERSP) or its +Z axis (ORTHO) gives e;
- lights: Object Info of each light object (live: the modifier depends on the light's transform),
  colour × study intensity through SUM drivers (livelinks).

FLOAT_COLOR, not byte colours: byte colour attributes are decoded from sRGB and quantised.
"""

import bpy

from .. import livelinks
from . import common

GROUP_PREFIX = "Phong Study Geometry"


def remove_modifier(obj):
    """Remove the object's "Phong Study" modifier and its node group if nothing else uses it."""
    mod = obj.modifiers.get(common.MODIFIER_NAME)
    if mod is None:
        return
    group = mod.node_group if mod.type == "NODES" else None
    obj.modifiers.remove(mod)
    if group is not None and group.users == 0 and group.name.startswith(GROUP_PREFIX):
        bpy.data.node_groups.remove(group)


def _needs_triangulate(obj):
    """Flat shading is per triangle, so faces with more corners are split in the modifier.

    Only when needed: a mesh of triangles with no modifier before ours is left as it is.
    Another modifier before ours may make quads, so then the node is kept.
    """
    others = [m for m in obj.modifiers if m.name != common.MODIFIER_NAME]
    if others:
        return True
    return any(p.loop_total != 3 for p in obj.data.polygons)


def _set_triangulate_methods(node):
    # 4.5 has enum properties; 5.x turned them into menu input sockets.
    if hasattr(node, "quad_method"):
        node.quad_method = "FIXED"
        node.ngon_method = "CLIP"
        return
    for sock_name, value in (("Quad Method", "Fixed"), ("N-gon Method", "Clip")):
        sock = node.inputs[sock_name]
        try:
            sock.default_value = value
        except TypeError:
            sock.default_value = value.upper()


def _object_info(g, obj_socket_or_obj, label):
    node = g.node("GeometryNodeObjectInfo", label=label, transform_space="ORIGINAL")
    if isinstance(obj_socket_or_obj, bpy.types.NodeSocket):
        g.tree.links.new(obj_socket_or_obj, node.inputs["Object"])
    else:
        node.inputs["Object"].default_value = obj_socket_or_obj
    return node


def _new_group(obj):
    name = f"{GROUP_PREFIX} · {obj.name}"
    group = bpy.data.node_groups.new(name, "GeometryNodeTree")
    group.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    group.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    if hasattr(group, "is_modifier"):
        group.is_modifier = True
    return group


def _modifier_group(obj):
    """The object's modifier and a node group it alone uses, emptied for a rebuild."""
    mod = obj.modifiers.get(common.MODIFIER_NAME)
    if mod is not None and mod.type != "NODES":
        raise ValueError(f"object '{obj.name}' has a modifier named '{common.MODIFIER_NAME}' "
                         "that is not a Geometry Nodes modifier: rename or remove it")
    if mod is None:
        mod = obj.modifiers.new(common.MODIFIER_NAME, "NODES")
    group = mod.node_group
    # A group shared with another object (e.g. after duplicating) must not be rebuilt in place.
    if group is None or group.users > 1 or not group.name.startswith(GROUP_PREFIX):
        group = _new_group(obj)
        mod.node_group = group
    else:
        livelinks.remove_drivers(group)
        for node in list(group.nodes):
            group.nodes.remove(node)
    # The study modifier goes last, so it sees the final geometry the renderer will draw.
    index = list(obj.modifiers).index(mod)
    if index != len(obj.modifiers) - 1 and hasattr(obj.modifiers, "move"):
        obj.modifiers.move(index, len(obj.modifiers) - 1)
    return mod, group


def build(obj, material, scene, lights, domain):
    """(Re)build the "Phong Study" modifier of ``obj`` for ``material``.

    domain : 'FACE' (flat: once per triangle at its centroid with its face normal) or
             'CORNER' (Gouraud: once per corner at its vertex with its corner normal)
    Returns the terms stored (a subset of common.TERMS).
    """
    if obj.type != "MESH":
        raise ValueError(f"object '{obj.name}' is a {obj.type}, not a mesh: flat and Gouraud "
                         "shading need mesh faces")
    settings = material.phong_study
    terms = common.present_terms(settings, len(lights))
    mod, group = _modifier_group(obj)
    g = common.Graph(group)
    gin = group.nodes.new("NodeGroupInput")
    g.place(gin, 0)
    geometry = gin.outputs[0]
    if domain == "FACE" and _needs_triangulate(obj):
        tri = g.node("GeometryNodeTriangulate", label="triangles")
        _set_triangulate_methods(tri)
        group.links.new(geometry, tri.inputs["Mesh"])
        geometry = tri.outputs["Mesh"]

    if terms:
        self_info = _object_info(g, g.node("GeometryNodeSelfObject").outputs[0], "Self (M)")
        M = self_info.outputs["Transform"]
        inv = g.node("FunctionNodeInvertMatrix", (M,), label="M⁻¹")
        group.links.new(M, inv.inputs["Matrix"])
        nmat = g.node("FunctionNodeTransposeMatrix", (inv.outputs[0],), label="(M⁻¹)ᵀ")
        group.links.new(inv.outputs["Matrix"], nmat.inputs["Matrix"])

        pos = g.node("GeometryNodeInputPosition")
        P = g.node("FunctionNodeTransformPoint", (pos.outputs[0], M), label="world P")
        group.links.new(pos.outputs[0], P.inputs["Vector"])
        group.links.new(M, P.inputs["Transform"])
        P = P.outputs[0]

        nrm = g.node("GeometryNodeInputNormal", label="face / corner normal")
        if hasattr(nrm, "legacy_corner_normals"):
            nrm.legacy_corner_normals = False
        n_world = g.node("FunctionNodeTransformDirection", (nrm.outputs[0],), label="normal")
        group.links.new(nrm.outputs["Normal"], n_world.inputs["Direction"])
        group.links.new(nmat.outputs["Matrix"], n_world.inputs["Transform"])
        N = g.vmath("NORMALIZE", n_world.outputs[0], label="n")

        cam = _object_info(g, g.node("GeometryNodeInputActiveCamera").outputs[0], "camera")
        if scene.camera is not None and scene.camera.data.type == "ORTHO":
            E = _axis_z(g, cam)
        else:
            E = g.vmath("NORMALIZE", g.vmath("SUBTRACT", cam.outputs["Location"], P), label="e")

        per_term = {t: [] for t in terms}
        for light_obj in lights:
            info = _object_info(g, light_obj, light_obj.name)
            radiance = common.radiance_node(g, f"c_l {light_obj.name}")
            common.drive_radiance(radiance, light_obj)
            ltype = light_obj.data.type
            light = {"type": ltype, "radiance": radiance.outputs["Vector"],
                     "attenuation": common.light_attenuation(light_obj.data),
                     "position": info.outputs["Location"]}
            if ltype in ("SUN", "SPOT"):
                light["axis"] = _axis_z(g, info)
            if ltype == "SPOT":
                light["spot"] = (_driven_value(g, light_obj, "spot_size"),
                                 _driven_value(g, light_obj, "spot_blend"))
            out = common.light_terms(g, P, N, E, light, common.material_coefficients(settings),
                                     terms, settings.specular_model, settings.exponent)
            for term in terms:
                per_term[term].append(out[term])
        for term in terms:
            total = g.add_all(per_term[term], label=f"Σ {term}")
            store = g.node("GeometryNodeStoreNamedAttribute", (geometry, total),
                           label=f"store {term}", data_type="FLOAT_COLOR", domain=domain)
            store.inputs["Name"].default_value = common.ATTRIBUTES[term]
            group.links.new(geometry, store.inputs["Geometry"])
            group.links.new(total, store.inputs["Value"])
            geometry = store.outputs["Geometry"]

    gout = group.nodes.new("NodeGroupOutput")
    g.place(gout, max(g._depth.values()) + 1)
    group.links.new(geometry, gout.inputs[0])
    obj.update_tag()
    return terms


def _axis_z(g, info):
    """The +Z axis of an Object Info's world transform (unnormalised)."""
    node = g.node("FunctionNodeTransformDirection", (info.outputs["Transform"],), label="+Z")
    node.inputs["Direction"].default_value = (0.0, 0.0, 1.0)
    g.tree.links.new(info.outputs["Transform"], node.inputs["Transform"])
    return node.outputs[0]


def _driven_value(g, light_obj, prop):
    node = g.node("ShaderNodeValue", label=f"{light_obj.name} {prop}")
    node.outputs[0].default_value = getattr(light_obj.data, prop)
    livelinks.drive_from_property(node.outputs[0], "default_value", -1, "LIGHT",
                                  light_obj.data, prop)
    return node.outputs[0]
