"""What the formula is given at a hit: the shading normal n and the eye vector e, and whether
the lit test n·L > 0 is a float32 tie there.

Follows "Shading modes, precisely" in ``docs/scene-format.md``: a per-pixel (Phong-mode) normal
is the corner normals mixed with the hit's 3D barycentrics, renormalised (a zero one falls back
to n_f), and flipped to face the viewer on a back face (n_f · e < 0), as Cycles and EEVEE flip N;
e is normalise(camera position − point) for a perspective camera and the camera's +Z axis for an
orthographic one. The numpy definitions; ``backend.NumbaBackend.phong_pixels`` mirrors them.
"""

from __future__ import annotations

import numpy as np

from . import lighting
from .lighting import dot, normalize
from .tolerances import DEGENERATE_NORMAL_SQ, FLOAT32_POSITION_ULPS


def _fallback(n, face):
    """Normalise n (..., 3); where it is (near) zero use ``face`` (broadcastable, unit)."""
    sq = dot(n, n)[..., None]
    return np.where(sq < DEGENERATE_NORMAL_SQ, face, normalize(n))


def eye_vectors(camera, points, slips=None):
    """Unit vectors towards the viewer at world points (..., 3) (``slips.constant_eye``: the
    camera's axis everywhere)."""
    points = np.asarray(points, dtype=np.float64)
    if camera.type == "ORTHO" or (slips and slips.constant_eye):
        return np.broadcast_to(camera.view_axis, points.shape)
    return normalize(camera.position - points)


def phong_normals(camera, geom, tris, bary, points, slips=None):
    """Per-pixel shading normals (n, 3), unit: interpolated corner normals, renormalised, zero →
    n_f, flipped towards the viewer on back faces (``slips.unnormalised``: not renormalised).
    Also returns e (n, 3)."""
    cn = geom.corner_normal[tris]
    n = bary[:, 0, None] * cn[:, 0] + bary[:, 1, None] * cn[:, 1] + bary[:, 2, None] * cn[:, 2]
    face = geom.face_normal[tris]
    if slips and slips.unnormalised:
        n = np.where(dot(n, n)[:, None] < DEGENERATE_NORMAL_SQ, face, n)
    else:
        n = _fallback(n, face)
    e = eye_vectors(camera, points, slips)
    back = dot(face, e) < 0
    n = np.where(back[:, None], -n, n)
    return n, e


def tie_scale(camera):
    """(cam, eps) of :func:`terminator_ties`: the camera's largest coordinate (at least 1)
    and the float32 relative noise of a hit position (FLOAT32_POSITION_ULPS ulps)."""
    cam = max(float(np.abs(camera.matrix_world[:3, 3]).max()), 1.0)
    return cam, FLOAT32_POSITION_ULPS * float(np.finfo(np.float32).eps)


def terminator_ties(camera, points, n, lights):
    """Per-pixel (phong-mode) samples where the lit test n·L > 0 is a tie at float32 precision.

    A point light lying in (or within float32 noise of) a surface's tangent plane makes n·L = 0
    there; the specular term jumps at n·L = 0 (rule 2: nothing on the unlit side), so a renderer
    whose hit positions are rounded to float32 may land on either side. The comparison then
    accepts both (``Shaded.variants``). Suns are not ties: their L carries no position noise.

    points, n : (k, 3) world positions and unit shading normals
    returns : (k, lights) bool, which lights are tied at which point
    """
    tie = np.zeros((len(points), len(lights)), dtype=bool)
    cam, eps = tie_scale(camera)
    point_like = np.flatnonzero(lights.kind != lighting.SUN)
    if not len(point_like):
        return tie
    extent = np.abs(points).max(axis=1)
    n_dot_p = dot(n, points)
    for i in point_like:
        pos = lights.position[i]
        height = dot(n, pos) - n_dot_p              # light's distance from the tangent plane
        scale = np.maximum(extent, max(float(np.abs(pos).max()), cam))
        tie[:, i] = np.abs(height) <= eps * scale
    return tie
