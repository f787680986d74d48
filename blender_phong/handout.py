"""The scene handout: a study scene as plain files any student renderer can read.

``write_handout(scene, DIR)`` writes, for students, ``DIR/scene.json`` (the matrices of the
lecture's chain p' = D P C⁻¹ M p, the lights, the model and the materials;
``docs/handout-format.md``), ``DIR/meshes/NAME.obj`` (triangles, object space, corner normals)
and ``DIR/README.md`` (the conventions in plain words); for the instructor only, the reference
images in the sibling folder ``DIR-instructor/`` (never inside DIR: a folder handed out whole
must not carry the answer).

``load_handout(DIR)`` reads the student files back into a :class:`blender_phong.scene.Scene`
(the camera rebuilt from P, checked to give P again), so the grader judges exactly what the
students were given, from nothing else.

The format (its constants, :class:`Handout`) lives in ``handout_format``, writing in
``handout_write``, reading in ``handout_read``; this module is where callers import them from.
"""

from __future__ import annotations

from .handout_format import (
    FLAT_POINTS,
    FORMAT,
    INSTRUCTOR_SUFFIX,
    MATRIX_AGREEMENT,
    MAX_JSON_BYTES,
    OBJ_BYTES_FACTOR,
    SPECULAR_MODELS,
    VERSION,
    Handout,
    HandoutError,
    instructor_folder,
)
from .handout_read import camera_from_matrices, load_handout, read_obj
from .handout_write import handout_doc, readme_text, write_handout, write_pfm, write_references

__all__ = ["FLAT_POINTS", "FORMAT", "INSTRUCTOR_SUFFIX", "MATRIX_AGREEMENT", "MAX_JSON_BYTES",
           "OBJ_BYTES_FACTOR", "SPECULAR_MODELS", "VERSION", "Handout", "HandoutError",
           "camera_from_matrices", "handout_doc", "instructor_folder", "load_handout",
           "read_obj", "readme_text", "write_handout", "write_pfm", "write_references"]
