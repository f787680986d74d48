"""Gouraud (per-vertex) shading with nodes.

The object's "Phong Study" modifier (geometry.py) evaluates the formula once per face corner,
at the vertex's world position with the corner normal, with the coefficients of the corner's
face's material, and stores the terms as CORNER-domain FLOAT_COLOR attributes. Cycles and EEVEE
interpolate corner attributes over each triangle with perspective-correct barycentrics: the
lecture's interpolated colours.
"""

from . import common


def build(obj, material, scene, lights):
    """(Re)build the shader of ``material`` for Gouraud shading (``build_study`` rebuilds the
    modifier of ``obj`` from all its materials). Returns the material's node tree."""
    terms = common.present_terms(material.phong_study, len(lights))
    return common.attribute_shader(material, terms, "GOURAUD")
