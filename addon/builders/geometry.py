"""The "Phong Study" Geometry Nodes modifier: the formula evaluated once per triangle (flat) or
once per face corner (Gouraud), stored as FLOAT_COLOR attributes for the shader to show, and
for per-pixel materials the corner normals at full float32 precision.

One modifier per object serves all its study materials: each face is lit with the coefficients
of the material its ``material_index`` picks (Index Switch), flat materials' faces on the FACE
domain and Gouraud materials' faces on the CORNER domain, so one object can mix both.

Where each quantity comes from (all world space, as docs/scene-format.md requires):
- positions: Position through Self Object's transform M (on the FACE domain Position is the
  mean of the triangle's three vertices, i.e. its centroid, and M is affine so the order of
  averaging and transforming does not matter);
- normals: through the normal matrix (M⁻¹)ᵀ, then normalised. On the FACE domain the cross
  product (p1 − p0) × (p2 − p0) of the triangle's own corners (the Normal node would give the
  mean of the custom normals there); on the CORNER domain the Normal node's corner normal
  (sharp edges and custom normals included, the same values the export reads from
  ``mesh.corner_normals``);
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


def _needs_triangulate(obj, flat, per_corner):
    """Whether the modifier splits faces with more than three corners into triangles.

    flat : some slot is flat: flat shading is per triangle, so faces with more corners are
        split (a mesh of triangles with no modifier before ours is left as it is; another
        modifier before ours may make quads, so then the node is kept).
    per_corner : some slot is Gouraud or per-pixel (both read corner normals): Cycles
        shades each triangle of a flat (sharp) polygon with that triangle's own normal where
        the mesh has no custom normals (see ``export._cycles_uses_face_normals``), which a
        corner shared by two triangles of a quad cannot hold; split such polygons so each
        triangle has its own corners. Not done with custom normals, which the Triangulate node
        does not keep (measured: corner normals moved by up to 0.31 on a smooth quad pair in
        4.5 and 5.3).
    """
    mesh = obj.data
    if flat:
        others = [m for m in obj.modifiers if m.name != common.MODIFIER_NAME]
        if others or any(p.loop_total != 3 for p in mesh.polygons):
            return True
    if per_corner and not mesh.has_custom_normals:
        return any(p.loop_total != 3 and not p.use_smooth for p in mesh.polygons)
    return False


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


def node_mode(material):
    """The material's shading mode when it is a node-backend study material, else None."""
    if material is None:
        return None
    s = material.phong_study
    if not s.is_study or s.backend != "NODES":
        return None
    return s.shading_mode


def reads_corner_normals(material):
    """Whether ``material`` is a per-pixel study material of either backend: both shade with
    the modifier's float32 corner-normal attribute (``common.NORMAL_ATTRIBUTE``)."""
    if material is None:
        return False
    s = material.phong_study
    return s.is_study and s.shading_mode == "PHONG"


def slot_materials(obj, material=None):
    """The materials of ``obj``'s slots, in slot order (what ``material_index`` picks from).

    An object without slots shows ``material`` (the one being built) if given, so a material
    built for a slot-less object still gets its data.
    """
    slots = [slot.material for slot in obj.material_slots]
    if not slots and material is not None:
        slots = [material]
    return slots


def needs_modifier(obj, material=None):
    """Whether any of ``obj``'s slots holds a node-backend study material (every node mode
    reads data the modifier stores) or an OSL per-pixel one (it reads the corner normals)."""
    return any(node_mode(m) is not None or reads_corner_normals(m)
               for m in slot_materials(obj, material))


def rebuild(obj, scene, lights, material=None):
    """(Re)build ``obj``'s "Phong Study" modifier from every study material in its slots.

    Each material's coefficients, exponent and specular model light the faces whose
    ``material_index`` picks it (clamped to the last slot, as Blender draws an index past it):
    flat materials' faces get FACE attributes, Gouraud materials' faces CORNER attributes, each
    term selected per face by an Index Switch on the material index. Materials of other modes
    or backends may get any value there (their shaders do not read these attributes). Removes the
    modifier when no slot needs it.

    material : the material being built (used for an object with no slots)
    Phong (per-pixel) materials, node or OSL backend, get the unit world-space corner normals as
    a FLOAT_VECTOR CORNER attribute (``common.NORMAL_ATTRIBUTE``) for their shader to
    interpolate.

    Returns dict domain ('FACE' | 'CORNER') → the terms stored on that domain, and 'NORMAL' →
    ('normal',) when the corner normals are stored.
    """
    slots = slot_materials(obj, material)
    if not needs_modifier(obj, material):
        remove_modifier(obj)
        return {}
    if obj.type != "MESH":
        raise ValueError(f"object '{obj.name}' is a {obj.type}, not a mesh: the study shades "
                         "mesh faces only")
    mod, group = _modifier_group(obj)
    g = common.Graph(group)
    gin = group.nodes.new("NodeGroupInput")
    g.place(gin, 0)
    geometry = gin.outputs[0]
    modes = {node_mode(m) for m in slots}
    per_pixel = any(reads_corner_normals(m) for m in slots)
    if _needs_triangulate(obj, "FLAT" in modes, per_pixel or "GOURAUD" in modes):
        tri = g.node("GeometryNodeTriangulate", label="triangles")
        common.set_triangulate_methods(tri)
        group.links.new(geometry, tri.inputs["Mesh"])
        geometry = tri.outputs["Mesh"]

    stored = {}
    shared = None
    for mode, domain in DOMAINS.items():
        # Per slot: the material lit on this domain, or None (black there).
        per_slot = [m if node_mode(m) == mode else None for m in slots]
        terms = _union_terms([m for m in per_slot if m is not None], len(lights))
        if not terms:
            continue
        if shared is None:
            shared = _shared_inputs(g, scene, lights)
        N = _face_normal(g, shared["nmat"]) if domain == "FACE" \
            else _corner_normal(g, shared["nmat"])
        totals = {}  # material name → term → socket
        for m in dict.fromkeys(m for m in per_slot if m is not None):
            totals[m.name] = _material_terms(g, shared, N, m, len(lights))
        index = _slot_index(g, len(slots)) if len(totals) > 1 else None
        for term in terms:
            choices = [totals[m.name].get(term) if m is not None else None for m in per_slot]
            value = _select(g, index, choices)
            store = g.node("GeometryNodeStoreNamedAttribute", (geometry, value),
                           label=f"store {mode.lower()} {term}", data_type="FLOAT_COLOR",
                           domain=domain)
            store.inputs["Name"].default_value = common.attribute_name(term, mode)
            group.links.new(geometry, store.inputs["Geometry"])
            group.links.new(value, store.inputs["Value"])
            geometry = store.outputs["Geometry"]
        stored[domain] = terms

    if per_pixel:
        # Per pixel: the unit world corner normals as a float32 CORNER attribute, which Cycles
        # and EEVEE interpolate exactly; Cycles 5.x keeps its own shading normal N at reduced
        # precision (measured: Geometry Normal off by up to 3.3e-5 on 5.3.0, 1.4e-7 on 4.5 and
        # for this attribute). World space here, because the shader's Vector Transform (Normal,
        # Object → World) was measured not to apply (M⁻¹)ᵀ under non-uniform scale; Self
        # Object keeps it live as the object moves.
        if shared is None:
            shared = _shared_inputs(g, scene, lights)
        n_world = _corner_normal(g, shared["nmat"])
        store = g.node("GeometryNodeStoreNamedAttribute", (geometry, n_world),
                       label="store corner normal", data_type="FLOAT_VECTOR", domain="CORNER")
        store.inputs["Name"].default_value = common.NORMAL_ATTRIBUTE
        group.links.new(geometry, store.inputs["Geometry"])
        group.links.new(n_world, store.inputs["Value"])
        geometry = store.outputs["Geometry"]
        stored["NORMAL"] = ("normal",)

    gout = group.nodes.new("NodeGroupOutput")
    g.place(gout, max(g._depth.values()) + 1)
    group.links.new(geometry, gout.inputs[0])
    obj.update_tag()
    return stored


#: Shading mode → the attribute domain its modifier data lives on.
DOMAINS = {"FLAT": "FACE", "GOURAUD": "CORNER"}


def _union_terms(materials, n_lights):
    present = set()
    for m in materials:
        present.update(common.present_terms(m.phong_study, n_lights))
    return tuple(t for t in common.TERMS if t in present)


def _shared_inputs(g, scene, lights):
    """Nodes every material and domain uses: M, (M⁻¹)ᵀ, world P, e, and per light its Object
    Info and c_l (drivers). Position is a field, so one node serves both domains: on FACE it
    is the centroid (the mean of the triangle's vertices; M is affine, so averaging and
    transforming commute), on CORNER the corner's vertex."""
    group = g.tree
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

    cam = _object_info(g, g.node("GeometryNodeInputActiveCamera").outputs[0], "camera")
    if scene.camera is not None and scene.camera.data.type == "ORTHO":
        E = _axis_z(g, cam)
    else:
        E = g.vmath("NORMALIZE", g.vmath("SUBTRACT", cam.outputs["Location"], P), label="e")

    light_specs = []
    for light_obj in lights:
        info = _object_info(g, light_obj, light_obj.name)
        radiance = common.radiance_node(g, f"c_l {light_obj.name}")
        common.drive_radiance(radiance, light_obj)
        ltype = light_obj.data.type
        light = {"type": ltype, "radiance": radiance.outputs["Vector"],
                 "attenuation": common.light_attenuation(light_obj.data),
                 "position": info.outputs["Location"]}
        if ltype == "SUN":
            light["axis"] = _axis_z(g, info)
        light_specs.append(light)
    return {"nmat": nmat.outputs["Matrix"], "P": P, "E": E, "lights": light_specs}


def _to_world_normal(g, n_object, nmat, label):
    node = g.node("FunctionNodeTransformDirection", (n_object,), label=label)
    g.tree.links.new(n_object, node.inputs["Direction"])
    g.tree.links.new(nmat, node.inputs["Transform"])
    return g.vmath("NORMALIZE", node.outputs[0], label="n")


def _face_normal(g, nmat):
    """n_f = normalise((M⁻¹)ᵀ · ((p1 − p0) × (p2 − p0))) of each (triangulated) face.

    Built from the face's own corner positions because the Normal node on the FACE domain
    returns the mean of the corner normals when the mesh has custom normals, not the
    triangle's geometric normal."""
    tree = g.tree
    corners = []
    for k in range(3):
        cof = g.node("GeometryNodeCornersOfFace", label=f"corner {k}")
        cof.inputs["Sort Index"].default_value = k
        voc = g.node("GeometryNodeVertexOfCorner", (cof.outputs[0],), label=f"vertex {k}")
        tree.links.new(cof.outputs["Corner Index"], voc.inputs["Corner Index"])
        pos = g.node("GeometryNodeInputPosition")
        at = g.node("GeometryNodeFieldAtIndex", (voc.outputs[0], pos.outputs[0]),
                    label=f"p{k}", domain="POINT", data_type="FLOAT_VECTOR")
        tree.links.new(pos.outputs[0], at.inputs["Value"])
        tree.links.new(voc.outputs["Vertex Index"], at.inputs["Index"])
        corners.append(at.outputs["Value"])
    e1 = g.vmath("SUBTRACT", corners[1], corners[0], label="p1 − p0")
    e2 = g.vmath("SUBTRACT", corners[2], corners[0], label="p2 − p0")
    cross = g.vmath("CROSS_PRODUCT", e1, e2, label="(p1 − p0) × (p2 − p0)")
    return _to_world_normal(g, cross, nmat, "face normal")


def _corner_normal(g, nmat):
    """The corner normal (sharp edges and custom normals included) in world space, unit."""
    nrm = g.node("GeometryNodeInputNormal", label="corner normal")
    if hasattr(nrm, "legacy_corner_normals"):
        nrm.legacy_corner_normals = False
    return _to_world_normal(g, nrm.outputs["Normal"], nmat, "corner normal")


def _material_terms(g, shared, N, material, n_lights):
    """dict term → socket: Σ over lights of ``material``'s present terms at (P, N, e)."""
    settings = material.phong_study
    terms = common.present_terms(settings, n_lights)
    per_term = {t: [] for t in terms}
    coeffs = common.material_coefficients(settings)
    for light in shared["lights"]:
        out = common.light_terms(g, shared["P"], N, shared["E"], light, coeffs, terms,
                                 settings.specular_model, settings.exponent, material.name)
        for term in terms:
            per_term[term].append(out[term])
    return {t: g.add_all(per_term[t], label=f"Σ {t} {material.name}") for t in terms}


def _slot_index(g, n_slots):
    """The face's material index clamped to [0, n_slots − 1], as Blender picks the slot."""
    idx = g.node("GeometryNodeInputMaterialIndex").outputs[0]
    lo = g.node("FunctionNodeIntegerMath", (idx,), label="≥ 0", operation="MAXIMUM")
    g.tree.links.new(idx, lo.inputs[0])
    lo.inputs[1].default_value = 0
    hi = g.node("FunctionNodeIntegerMath", (lo.outputs[0],), label="≤ last slot",
                operation="MINIMUM")
    g.tree.links.new(lo.outputs[0], hi.inputs[0])
    hi.inputs[1].default_value = n_slots - 1
    return hi.outputs[0]


def _select(g, index, choices):
    """``choices[index]`` per face (None: black). With no index every choice is the same
    material's (or None), so the first non-None one is the value."""
    if index is None:
        value = next((c for c in choices if c is not None), None)
        return value if value is not None else _black(g)
    node = g.node("GeometryNodeIndexSwitch", [index] + [c for c in choices if c is not None],
                  label="per material", data_type="VECTOR")
    while len([s for s in node.inputs if s.name.isdigit()]) < len(choices):
        node.index_switch_items.new()
    g.tree.links.new(index, node.inputs["Index"])
    for k, c in enumerate(choices):
        sock = node.inputs[str(k)]
        if c is None:
            sock.default_value = (0.0, 0.0, 0.0)
        else:
            g.tree.links.new(c, sock)
    return node.outputs[0]


def _black(g):
    node = g.node("FunctionNodeInputVector", label="black")
    node.vector = (0.0, 0.0, 0.0)
    return node.outputs[0]


def _axis_z(g, info):
    """The +Z axis of an Object Info's world transform (unnormalised)."""
    node = g.node("FunctionNodeTransformDirection", (info.outputs["Transform"],), label="+Z")
    node.inputs["Direction"].default_value = (0.0, 0.0, 1.0)
    g.tree.links.new(info.outputs["Transform"], node.inputs["Transform"])
    return node.outputs[0]

