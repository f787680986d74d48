"""Named mistakes of a student renderer, as options of the evaluator (``Slips``).

Each mistake the grader's diagnosis knows (``docs/grading.md``, the catalogue in
:mod:`blender_phong.diagnosis`) is the evaluator with one documented deviation switched on; the
deviations that live inside the shading pipeline are the flags of :class:`Slips`, read by
``shading`` (where the formula is evaluated) and ``lighting`` (the formula). The others are a
changed scene (Blinn for Phong, the wrong mode, lights in camera space), a changed sample
offset (pixel centres at integer coordinates) or a change of the image (flipped rows, the sRGB
curve twice or not at all, a term left out): those live in the catalogue. All flags False is
the formula itself, bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass, fields


@dataclass(frozen=True)
class Slips:
    """Deviations of the evaluation from the formula, each one student mistake.

    normals_by_model : corner normals to world space by M instead of (M⁻¹)ᵀ (then normalised)
    unnormalised : per-pixel (phong) normals interpolated but not renormalised
    unclamped_diffuse : k_d (n·L) without max(0, ·): negative diffuse on the unlit side
    unclamped_specular : (R·e)^p (or (n·h)^p) without max(0, ·) on the base
    specular_unlit : the specular term also where n·L ≤ 0
    constant_eye : e the camera's view axis everywhere, not from the point to the camera
    ambient_once : the ambient term k_a once, not Σ_l c_l k_a
    flat_first_corner : flat shading asked at the centroid done at the triangle's first
        corner (as listed) with that corner's normal
    """

    normals_by_model: bool = False
    unnormalised: bool = False
    unclamped_diffuse: bool = False
    unclamped_specular: bool = False
    specular_unlit: bool = False
    constant_eye: bool = False
    ambient_once: bool = False
    flat_first_corner: bool = False

    def __bool__(self):
        return any(getattr(self, f.name) for f in fields(self))


#: The formula itself.
NONE = Slips()


def active(slips):
    """True when ``slips`` (a :class:`Slips` or None) changes anything."""
    return slips is not None and bool(slips)
