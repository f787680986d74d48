"""Gouraud (per-vertex) shading with nodes.

The "Phong Study" modifier (geometry.py) evaluates the formula once per face corner, at the
vertex's world position with the corner normal, and stores the terms as CORNER-domain
FLOAT_COLOR attributes. Cycles and EEVEE interpolate corner attributes over each triangle with
perspective-correct barycentrics: the lecture's interpolated colours.
"""

from . import common, geometry


def build(obj, material, scene, lights):
    """(Re)build the modifier of ``obj`` and the shader of ``material`` for Gouraud shading.
    Returns the material's node tree."""
    terms = geometry.build(obj, material, scene, lights, domain="CORNER")
    return common.attribute_shader(material, terms)
