"""Value-only changes: a new k_a, k_d, k_s or p set into the sockets that hold it, with no
rebuild of the node tree and no recompile of the OSL shader.

A value lives in input 1 of the nodes ``common.tag_value`` marked (node backend: in the
material's light groups for per-pixel shading, in each object's "Phong Study" modifier for flat
and Gouraud), or in the OSL Script node's input of the same name. A change that alters what the
tree holds (a coefficient becoming zero or non-zero, so a term appears or goes; p becoming 0 or
leaving 0 under OSL, which drops or adds the pow) does not fit those sockets: ``set_values``
then reports False and the caller rebuilds.
"""

from . import common
from .osl_source import COEFFICIENT


def _set(socket, value, settings):
    new = getattr(settings, value)
    if value == "exponent":
        socket.default_value = float(new)
    elif len(socket.default_value) == 4:              # a colour socket (OSL)
        socket.default_value = (float(new[0]), float(new[1]), float(new[2]), 1.0)
    else:
        socket.default_value = tuple(float(x) for x in new)


def _expected(settings, n_lights, exponent_socket=True):
    """The values the tree of ``settings`` holds now, from what it must show."""
    terms = common.present_terms(settings, n_lights)
    want = set(terms)
    if "specular" in terms and exponent_socket:
        want.add("exponent")
    return want


def _tagged(trees, owner):
    """The nodes of ``trees`` tagged for material ``owner``."""
    return [node for tree in trees for node in tree.nodes
            if node.get(common.OWNER_KEY) == owner and common.VALUE_KEY in node]


def _set_tagged(nodes, settings, want):
    if {node[common.VALUE_KEY] for node in nodes} != want:
        return False
    for node in nodes:
        _set(node.inputs[1], node[common.VALUE_KEY], settings)
    return True


def _node_trees(material, users):
    """The trees holding ``material``'s values: its light groups (per pixel) or its objects'
    modifier groups (flat, Gouraud); None when one is missing (then only a rebuild will do)."""
    if material.phong_study.shading_mode == "PHONG":
        if material.node_tree is None:
            return None
        return [n.node_tree for n in material.node_tree.nodes
                if n.type == "GROUP" and n.node_tree is not None]
    trees = []
    for ob in users:
        mod = ob.modifiers.get(common.MODIFIER_NAME)
        if mod is None or mod.type != "NODES" or mod.node_group is None:
            return None
        trees.append(mod.node_group)
    return trees


def _set_osl(material, settings, n_lights):
    from .osl_builder import SCRIPT_NODE

    tree = material.node_tree
    node = tree.nodes.get(SCRIPT_NODE) if tree is not None else None
    if node is None or node.bl_idname != "ShaderNodeScript":
        return False
    terms = set(common.present_terms(settings, n_lights))
    has = {t for t in common.TERMS if COEFFICIENT[t] in node.inputs}
    # The OSL shader has no exponent parameter at p = 0 (no pow): p leaving or reaching 0
    # changes the source.
    exponent_zero = float(settings.exponent) == 0.0
    if has != terms or ("specular" in terms and ("exponent" in node.inputs) == exponent_zero):
        return False
    for term in terms:
        _set(node.inputs[COEFFICIENT[term]], term, settings)
    if "exponent" in node.inputs:
        _set(node.inputs["exponent"], "exponent", settings)
    return True


def set_values(material, users, n_lights):
    """Set ``material.phong_study``'s k_a, k_d, k_s and p into the sockets of its built tree.

    users : the mesh objects using ``material`` (their modifiers hold flat and Gouraud values)
    n_lights : the number of study lights (none: no term at all)
    Returns True when done in place, False when the tree does not hold these values as sockets
    (not built yet, or a term or the pow appears or goes): the caller rebuilds.
    """
    settings = material.phong_study
    if not users:
        return False
    if settings.backend == "OSL":
        return _set_osl(material, settings, n_lights)
    trees = _node_trees(material, users)
    if trees is None:
        return False
    want = _expected(settings, n_lights)
    nodes = _tagged(trees, material.name)
    if not want:
        return not nodes
    # Every tree must hold every value (each light block, each object's modifier).
    for tree in trees:
        if {n[common.VALUE_KEY] for n in _tagged([tree], material.name)} != want:
            return False
    return _set_tagged(nodes, settings, want)
