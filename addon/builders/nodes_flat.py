"""Flat (per-triangle) shading with nodes.

The object's "Phong Study" modifier (geometry.py) evaluates the formula once per triangle, at
its world centroid with its face normal, with the coefficients of the triangle's own material,
and stores the terms as FACE-domain FLOAT_COLOR attributes; the shader reads them with Attribute
nodes, so every pixel of a triangle shows that one colour.
"""

from . import common


def build(obj, material, scene, lights):
    """(Re)build the shader of ``material`` for flat shading (``build_study`` rebuilds the
    modifier of ``obj`` from all its materials). Returns the material's node tree."""
    terms = common.present_terms(material.phong_study, len(lights))
    return common.attribute_shader(material, terms, "FLAT")
