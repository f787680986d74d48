"""Shared node helpers for the node backend: a small graph builder and the lecture's formula for
one light, written once and used in both shader trees (per pixel) and geometry-node trees (per
triangle / per corner).

Why one formula for both tree kinds: Math and Vector Math nodes (``ShaderNodeMath``,
``ShaderNodeVectorMath``) exist in shader and geometry-node trees alike, so the per-pixel and the
per-triangle/corner variants share every node of the lighting and cannot drift apart.

All vectors are world space. Colours are carried as 3-vectors (linear RGB) because Vector Math
multiplies component-wise; they are converted to colour sockets only at the AOV/attribute end.
"""

import bpy

from blender_phong import tolerances, variants

#: The three Phong terms, in the order of the AOVs and of the formula's sum.
TERMS = variants.TERMS



def attribute_name(term, mode):
    """Name of the FLOAT_COLOR attribute the "Phong Study" modifier writes for ``term`` in
    ``mode`` ('FLAT': FACE domain, 'GOURAUD': CORNER domain). One name per domain, because an
    object whose materials mix the two modes carries both."""
    return f"phong_study_{mode.lower()}_{term}"


#: FLOAT_VECTOR CORNER attribute: the unit world-space corner normals, for per-pixel shading.
NORMAL_ATTRIBUTE = "phong_study_normal"

#: An interpolated normal shorter than this is zero: the shading falls back to the true normal.
ZERO_NORMAL_LENGTH = tolerances.ZERO_NORMAL_LENGTH

#: Name of the geometry-nodes modifier (docs/architecture.md, builder contract).
MODIFIER_NAME = "Phong Study"

#: Coefficients at or below this are treated as zero: the term is left out of the shader.
ZERO_COEFFICIENT = 0.0

_COLUMN = 200
_ROW = 170


def set_triangulate_methods(node):
    """Quads FIXED, n-gons CLIP on a Triangulate node: the triangles Cycles renders are then the
    evaluated mesh's loop triangles, which the export reads. 4.5 has enum properties; 5.x made
    them menu input sockets (display names, upper case in some builds)."""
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


def present_terms(settings, n_lights):
    """The terms the formula needs for this material: a zero coefficient drops its term, and
    with no light there is no term at all (Σ over no lights is black).

    settings : material.phong_study (``ambient``, ``diffuse``, ``specular`` linear RGB)
    Returns a tuple, a subset of TERMS in TERMS order.
    """
    if n_lights == 0:
        return ()
    return tuple(t for t in TERMS if max(getattr(settings, t)) > ZERO_COEFFICIENT)


class Graph:
    """Adds nodes to one node tree and links them; inputs may be sockets or constants.

    Nodes are laid out in columns by their depth (1 + the deepest input), so a generated tree
    reads left to right in the node editor.
    """

    def __init__(self, tree, x0=0.0, y0=0.0):
        self.tree = tree
        self.x0 = x0
        self.y0 = y0
        self._depth = {}
        self._rows = {}

    # -- generic ------------------------------------------------------------------------------

    def node(self, idname, inputs=(), label=None, **props):
        """New node of type ``idname`` with ``props`` set, placed after its ``inputs`` sockets."""
        node = self.tree.nodes.new(idname)
        for key, value in props.items():
            setattr(node, key, value)
        if label:
            node.label = label
        depth = 1 + max((self._depth.get(s.node.name, 0) for s in inputs
                         if isinstance(s, bpy.types.NodeSocket)), default=0)
        self.place(node, depth)
        return node

    def place(self, node, depth):
        row = self._rows.get(depth, 0)
        self._rows[depth] = row + 1
        self._depth[node.name] = depth
        node.location = (self.x0 + depth * _COLUMN, self.y0 - row * _ROW)

    def set_input(self, socket, value):
        """Link ``value`` into ``socket`` if it is a socket, else set it as the default."""
        if isinstance(value, bpy.types.NodeSocket):
            self.tree.links.new(value, socket)
        elif value is not None:
            socket.default_value = value

    # -- math ----------------------------------------------------------------------------------

    def math(self, operation, a, b=None, label=None, clamp=False):
        """Scalar Math node (its result clamped to [0, 1] with ``clamp``); returns its output
        socket."""
        node = self.node("ShaderNodeMath", (a, b), label=label, operation=operation)
        node.use_clamp = clamp
        self.set_input(node.inputs[0], a)
        if b is not None:
            self.set_input(node.inputs[1], b)
        return node.outputs[0]

    def vmath(self, operation, a, b=None, scale=None, label=None):
        """Vector Math node; returns its 'Value' output for DOT_PRODUCT/LENGTH/DISTANCE, else its
        'Vector' output."""
        node = self.node("ShaderNodeVectorMath", (a, b, scale), label=label, operation=operation)
        self.set_input(node.inputs[0], a)
        if b is not None:
            self.set_input(node.inputs[1], b)
        if scale is not None:
            self.set_input(node.inputs[3], scale)
        if operation in ("DOT_PRODUCT", "LENGTH", "DISTANCE"):
            return node.outputs["Value"]
        return node.outputs["Vector"]

    def add_all(self, sockets, label=None):
        """Sum of vector sockets (a chain of ADD nodes); None for an empty list."""
        total = None
        for s in sockets:
            total = s if total is None else self.vmath("ADD", total, s, label=label)
        return total


def radiance_node(g, label):
    """A Vector Math SCALE node computing c_l = colour × intensity.

    Its ``inputs[0]`` (the colour, 3 floats) and ``inputs[3]`` (the intensity) are left for
    drivers from the light (livelinks), so c_l follows the light with no rebuild.
    Returns the node.
    """
    node = g.node("ShaderNodeVectorMath", label=label, operation="SCALE")
    node.inputs[0].default_value = (1.0, 1.0, 1.0)
    node.inputs[3].default_value = 1.0
    return node


def drive_radiance(node, light_obj):
    """Drivers from the light's c_l (colour and scale, ``livelinks``) into a
    :func:`radiance_node`."""
    from .. import livelinks

    livelinks.drive_light_color(node.inputs[0], "default_value", light_obj)
    livelinks.drive_light_intensity(node.inputs[3], "default_value", light_obj)


#: Custom properties on the nodes that hold a material's values (``tag_value``): which value
#: (a ``material.phong_study`` property name) and whose (the material's name).
VALUE_KEY = "phong_study_value"
OWNER_KEY = "phong_study_owner"

#: The material values a node tree holds as socket values (input 1 of the tagged node), so a
#: change of one sets sockets instead of rebuilding (``builders.values``).
VALUES = TERMS + ("exponent",)


def tag_value(socket, value, owner):
    """Mark the node of output ``socket`` as holding ``value`` (in its input 1) of material
    ``owner``; returns ``socket``."""
    socket.node[VALUE_KEY] = value
    socket.node[OWNER_KEY] = owner
    return socket


def light_terms(g, P, N, E, light, coeffs, terms, specular_model, exponent, owner=""):
    """One light's contribution to each present term, as vector sockets.

    g : Graph
    P, N, E : sockets, world position, unit normal, unit vector towards the viewer (e)
    light : dict with
        'type'      : 'POINT' | 'SUN' (livelinks.SUPPORTED_LIGHT_TYPES)
        'position'  : socket, world light position (POINT)
        'axis'      : socket, the light's world +Z axis, any length (SUN: towards the sun)
        'radiance'  : socket, c_l (colour × intensity)
        'attenuation' : None or (k_c, k_l, k_q) floats (not for SUN)
    coeffs : dict term → (r, g, b) floats, k_a / k_d / k_s
    terms : the present terms (a subset of TERMS)
    specular_model : 'PHONG' (max(R·e,0)^p) or 'BLINN' (max(n·h,0)^p)
    exponent : p ≥ 0
    owner : the material's name, tagged on the nodes holding k_a, k_d, k_s and p (``tag_value``)

    The stability rules of ``blender_phong.lighting`` hold here too: the specular base is
    clamped to [0, 1] before pow (rule 1), nothing specular where n·L ≤ 0 (rule 2), Blender's
    power gives 0⁰ = 1 (rule 3), a point light nearer than ``tolerances.LIGHT_AT_POINT`` gives
    L = 0, so ambient only (rule 4), and Normalize keeps a zero vector zero (rule 5).

    Returns dict term → socket. The whole light (ambient too) is scaled by attenuation, as
    OpenGL does; the specular term only lights the side facing the light (n·L > 0), as in the
    lecture's "lit side".
    """
    if light["type"] == "SUN":
        L = g.vmath("NORMALIZE", light["axis"], label="L")
        dist = None
    else:
        to_light = g.vmath("SUBTRACT", light["position"], P, label="light − P")
        dist = g.vmath("LENGTH", to_light, label="d")
        # Rule 4: L = 0 (so ambient only) where d < LIGHT_AT_POINT; 1 − [d < X] as one node.
        away = g.math("MULTIPLY_ADD", g.math("LESS_THAN", dist, tolerances.LIGHT_AT_POINT),
                      -1.0, label="d ≥ LIGHT_AT_POINT")
        away.node.inputs[2].default_value = 1.0
        L = g.vmath("SCALE", g.vmath("NORMALIZE", to_light), scale=away, label="L")

    # c: the light's colour after attenuation (a scalar factor on c_l).
    c = light["radiance"]
    if light.get("attenuation"):
        kc, kl, kq = light["attenuation"]
        # k_c + k_l d + k_q d², evaluated Horner-style as k_c + d (k_l + k_q d).
        inner = g.math("MULTIPLY", dist, kq)
        inner = g.math("ADD", inner, kl)
        denom = g.math("MULTIPLY", inner, dist)
        denom = g.math("ADD", denom, kc, label="k_c + k_l d + k_q d²")
        factor = g.math("DIVIDE", 1.0, denom, label="attenuation")
        c = g.vmath("SCALE", c, scale=factor, label="c_l (attenuated)")

    out = {}
    if "ambient" in terms:
        out["ambient"] = tag_value(g.vmath("MULTIPLY", c, coeffs["ambient"], label="c_l k_a"),
                                   "ambient", owner)
    need_ndl = "diffuse" in terms or "specular" in terms
    ndl = g.vmath("DOT_PRODUCT", N, L, label="n·L") if need_ndl else None
    if "diffuse" in terms:
        lam = g.math("MAXIMUM", ndl, 0.0, label="max(n·L, 0)")
        kd_c = tag_value(g.vmath("MULTIPLY", c, coeffs["diffuse"], label="c_l k_d"),
                         "diffuse", owner)
        out["diffuse"] = g.vmath("SCALE", kd_c, scale=lam, label="diffuse")
    if "specular" in terms:
        if specular_model == "BLINN":
            h = g.vmath("NORMALIZE", g.vmath("ADD", L, E), label="h")
            cos_s = g.vmath("DOT_PRODUCT", N, h, label="n·h")
        else:
            # Blender's reflect(I, N) = I − 2(N·I)N, so R = 2(n·L)n − L = reflect(−L, n).
            neg_L = g.vmath("SCALE", L, scale=-1.0, label="−L")
            R = g.vmath("REFLECT", neg_L, N, label="R")
            cos_s = g.vmath("DOT_PRODUCT", R, E, label="R·e")
        # Rule 1: clamp before pow, to [0, 1] as lighting.py does: float32 rounding can put a
        # unit R·e a few ulps above 1, which a large p would raise far above 1.
        base = g.math("MAXIMUM", cos_s, 0.0, label="clamp(·, 0, 1)", clamp=True)
        lobe = tag_value(g.math("POWER", base, float(exponent), label="clamp(·, 0, 1)^p"),
                         "exponent", owner)
        lit = g.math("GREATER_THAN", ndl, 0.0, label="lit side (n·L > 0)")
        lobe = g.math("MULTIPLY", lobe, lit)
        ks_c = tag_value(g.vmath("MULTIPLY", c, coeffs["specular"], label="c_l k_s"),
                         "specular", owner)
        out["specular"] = g.vmath("SCALE", ks_c, scale=lobe, label="specular")
    return out


def light_attenuation(light_data):
    """(k_c, k_l, k_q) if the light uses study attenuation, else None (SUN never does)."""
    from .. import scene_fields

    return scene_fields.light_attenuation(light_data)


def material_coefficients(settings):
    """dict term → (r, g, b) floats from material.phong_study."""
    return {t: tuple(float(x) for x in getattr(settings, t)) for t in TERMS}


def new_material_tree(material):
    """Empty ``material``'s node tree (creating it in 4.5, where new materials have none) and
    remove the drivers the previous build put on it. Returns the tree."""
    from .. import livelinks

    if material.node_tree is None:
        # 4.5: a new material has no tree until use_nodes is set; 5.x always has one and warns
        # when use_nodes is touched.
        material.use_nodes = True
    tree = material.node_tree
    livelinks.remove_drivers(tree)
    tree.nodes.clear()
    return tree


def shader_outputs(g, terms_sockets, label_prefix=""):
    """AOV outputs ``ambient``/``diffuse``/``specular`` and Emission = their sum → Material Output.

    terms_sockets : dict term → vector/colour socket for the present terms; an absent term's
    AOV writes black, so every study material has the same three AOVs.
    """
    tree = g.tree
    for i, term in enumerate(TERMS):
        aov = tree.nodes.new("ShaderNodeOutputAOV")
        aov.aov_name = term
        aov.label = f"AOV {term}"
        aov.location = (g.x0 + 9 * _COLUMN, g.y0 - i * _ROW)
        sock = terms_sockets.get(term)
        if sock is None:
            aov.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
        else:
            tree.links.new(sock, aov.inputs["Color"])
    total = g.add_all([terms_sockets[t] for t in TERMS if t in terms_sockets], label="sum")
    emission = tree.nodes.new("ShaderNodeEmission")
    emission.location = (g.x0 + 9 * _COLUMN, g.y0 - 3 * _ROW)
    emission.inputs["Strength"].default_value = 1.0
    if total is None:
        emission.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
    else:
        tree.links.new(total, emission.inputs["Color"])
    out = tree.nodes.new("ShaderNodeOutputMaterial")
    out.location = (g.x0 + 10 * _COLUMN, g.y0 - 3 * _ROW)
    out.target = "ALL"
    tree.links.new(emission.outputs["Emission"], out.inputs["Surface"])
    return out


def attribute_shader(material, terms, mode):
    """The shader side of flat and Gouraud: Attribute (FLOAT_COLOR written by the modifier) →
    AOVs and Emission. Cycles and EEVEE interpolate a CORNER attribute with 3D (perspective-
    correct) barycentrics and hold a FACE attribute constant, which is exactly Gouraud and flat.
    """
    tree = new_material_tree(material)
    g = Graph(tree)
    sockets = {}
    for term in terms:
        node = g.node("ShaderNodeAttribute", label=f"{term} (modifier)")
        node.attribute_type = "GEOMETRY"
        node.attribute_name = attribute_name(term, mode)
        sockets[term] = node.outputs["Color"]
    shader_outputs(g, sockets)
    return tree
