"""Flat (per-triangle) shading with nodes.

The "Phong Study" modifier (geometry.py) evaluates the formula once per triangle, at its world
centroid with its face normal, and stores the terms as FACE-domain FLOAT_COLOR attributes; the
shader reads them with Attribute nodes, so every pixel of a triangle shows that one colour.
"""

from . import common, geometry


def build(obj, material, scene, lights):
    """(Re)build the modifier of ``obj`` and the shader of ``material`` for flat shading.
    Returns the material's node tree."""
    terms = geometry.build(obj, material, scene, lights, domain="FACE")
    return common.attribute_shader(material, terms)
