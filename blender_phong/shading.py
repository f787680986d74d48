"""The three shading modes: where the lighting model is evaluated and how results reach pixels.

Follows "Shading modes, precisely" in ``docs/scene-format.md``:

- flat: one evaluation per triangle, at its world centroid with the face normal n_f (or, with
  ``flat_at = "provoking"``, at its last corner with that corner's normal, as GL_FLAT does);
- gouraud: one evaluation per triangle corner (world position, corner normal); pixels mix the
  three colours with the hit's 3D barycentrics;
- phong: per pixel, the corner normals mixed with the same barycentrics, renormalised, evaluated
  at the hit's world position; on a back face (n_f · e < 0) the normal is flipped to face the
  viewer, as Cycles and EEVEE flip N.

Normals reach world space by (M⁻¹)ᵀ and are normalised; a zero normal (or one that interpolates
to zero) falls back to n_f. e is normalise(camera position − point) for a perspective camera and
the camera's +Z axis for an orthographic one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import lighting, raster, transform
from .lighting import Terms, normalize
from .tolerances import DEGENERATE_NORMAL_SQ, FLOAT32_POSITION_ULPS


@dataclass
class Geometry:
    """Per-triangle shading data for a whole scene (global triangle ids as in the Soup).

    soup : raster.Soup (world-space corners, object ids)
    face_normal : (m, 3) float64, unit world-space n_f (zero for a degenerate triangle)
    corner_normal : (m, 3, 3) float64, unit world-space corner normals, zero ones replaced by n_f
    material : (m,) int64, scene material index of every triangle
    """

    soup: raster.Soup
    face_normal: np.ndarray
    corner_normal: np.ndarray
    material: np.ndarray


def prepare(scene):
    """Build :class:`Geometry` from a :class:`blender_phong.scene.Scene`."""
    soup = raster.soup(scene.objects)
    fns, cns, mats = [], [], []
    for ob in scene.objects:
        fn = normalize(transform.face_normals(ob.matrix_world, ob.positions, ob.triangles))
        cn = transform.transform_normals(ob.matrix_world, ob.corner_normals)
        fns.append(fn)
        cns.append(_fallback(cn, fn[:, None, :]))
        mats.append(ob.triangle_materials)
    if not fns:
        return Geometry(soup, np.zeros((0, 3)), np.zeros((0, 3, 3)), np.zeros(0, np.int64))
    return Geometry(soup, np.concatenate(fns), np.concatenate(cns), np.concatenate(mats))


def _dot(a, b):
    # written out: numpy's reductions over a length-3 last axis are several times slower
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def _fallback(n, face):
    """Normalise n (..., 3); where it is (near) zero use ``face`` (broadcastable, unit)."""
    sq = _dot(n, n)[..., None]
    return np.where(sq < DEGENERATE_NORMAL_SQ, face, normalize(n))


def eye_vectors(camera, points):
    """Unit vectors towards the viewer at world points (..., 3)."""
    points = np.asarray(points, dtype=np.float64)
    if camera.type == "ORTHO":
        return np.broadcast_to(camera.view_axis, points.shape)
    return normalize(camera.position - points)


def _empty_terms(n):
    return Terms(np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)))


def shade_pixels(scene, geom, rast, lights=None):
    """Shade every covered sample of a :class:`raster.Raster`.

    lights : lighting.LightArrays (packed from ``scene.lights`` when None)
    returns : (Terms with each term (H, W, 3), zero where nothing is hit,
               dict of lighting evaluations {"triangles", "corners", "pixels"})
    """
    terms, counts, _ = shade_pixels_with_ties(scene, geom, rast, lights)
    return terms, counts


def shade_pixels_with_ties(scene, geom, rast, lights=None):
    """:func:`shade_pixels`, plus the (H, W) bool mask of terminator ties, found from the same
    per-pixel normals (so they are computed once)."""
    if lights is None:
        lights = lighting.pack_lights(scene.lights)
    h, w = rast.triangle.shape
    tri_img = rast.triangle.reshape(-1)
    covered = np.flatnonzero(tri_img >= 0)
    tri = tri_img[covered]
    mat_of_px = geom.material[tri]
    out = _empty_terms(h * w)
    counts = {"triangles": 0, "corners": 0, "pixels": 0}
    ties = np.zeros(h * w, dtype=bool)
    bary = rast.barycentric.reshape(-1, 3)
    position = rast.position.reshape(-1, 3)
    for mi, material in enumerate(scene.materials):
        mine = np.flatnonzero(mat_of_px == mi)
        if not len(mine):
            continue
        sel, t = covered[mine], tri[mine]
        if material.shading == "phong":
            points = position[sel]
            n, e = phong_normals(scene.camera, geom, t, bary[sel], points)
            terms = lighting.shade_material(points, n, e, material, lights)
            if float(np.max(material.specular)) > 0:
                ties[sel] = _ties(scene.camera, points, n, lights)
            counts["pixels"] += len(sel)
        else:
            used = np.zeros(len(geom.material), dtype=bool)
            used[t] = True
            used = np.flatnonzero(used)
            lookup = np.empty(len(geom.material), dtype=np.int64)
            lookup[used] = np.arange(len(used))
            if material.shading == "flat":
                per_tri = _flat(scene.camera, geom, used, material, lights)
                terms = Terms(*(x[lookup[t]] for x in (per_tri.ambient, per_tri.diffuse,
                                                       per_tri.specular)))
                counts["triangles"] += len(used)
            else:
                per_corner = _gouraud(scene.camera, geom, used, material, lights)
                b = bary[sel]
                k = lookup[t]
                terms = Terms(*(b[:, 0, None] * x[k, 0] + b[:, 1, None] * x[k, 1]
                                + b[:, 2, None] * x[k, 2] for x in
                                (per_corner.ambient, per_corner.diffuse, per_corner.specular)))
                counts["corners"] += 3 * len(used)
        out.ambient[sel] = terms.ambient
        out.diffuse[sel] = terms.diffuse
        out.specular[sel] = terms.specular
    shaped = Terms(*(x.reshape(h, w, 3) for x in (out.ambient, out.diffuse, out.specular)))
    return shaped, counts, ties.reshape(h, w)


def _flat(camera, geom, tris, material, lights):
    """One evaluation per triangle in ``tris`` → Terms (k, 3)."""
    world = geom.soup.world[tris]
    if material.flat_at == "provoking":
        points = world[:, 2]
        normals = geom.corner_normal[tris, 2]
    else:
        points = world.mean(axis=1)
        normals = geom.face_normal[tris]
    return lighting.shade_material(points, normals, eye_vectors(camera, points), material,
                                   lights)


def _gouraud(camera, geom, tris, material, lights):
    """One evaluation per corner of the triangles in ``tris`` → Terms (k, 3, 3)."""
    points = geom.soup.world[tris]
    return lighting.shade_material(points, geom.corner_normal[tris],
                                   eye_vectors(camera, points), material, lights)


def phong_normals(camera, geom, tris, bary, points):
    """Per-pixel shading normals (n, 3), unit: interpolated corner normals, renormalised, zero →
    n_f, flipped towards the viewer on back faces. Also returns e (n, 3)."""
    cn = geom.corner_normal[tris]
    n = bary[:, 0, None] * cn[:, 0] + bary[:, 1, None] * cn[:, 1] + bary[:, 2, None] * cn[:, 2]
    face = geom.face_normal[tris]
    n = _fallback(n, face)
    e = eye_vectors(camera, points)
    back = _dot(face, e) < 0
    n = np.where(back[:, None], -n, n)
    return n, e


def _ties(camera, points, n, lights):
    """Per-pixel (phong-mode) samples where the lit test n·L > 0 is a tie at float32 precision.

    A point light lying in (or within float32 noise of) a surface's tangent plane makes n·L = 0
    there; the specular term jumps at n·L = 0 (rule 2: nothing on the unlit side), so a renderer
    whose hit positions are rounded to float32 may land on either side. Those pixels are excused
    from comparison like edge pixels. Suns are not ties: their L carries no position noise.

    points, n : (k, 3) world positions and unit shading normals; returns (k,) bool
    """
    tie = np.zeros(len(points), dtype=bool)
    cam = max(float(np.abs(camera.matrix_world[:3, 3]).max()), 1.0)
    eps = FLOAT32_POSITION_ULPS * np.finfo(np.float32).eps
    point_like = np.flatnonzero(lights.kind != lighting.SUN)
    if not len(point_like):
        return tie
    extent = np.abs(points).max(axis=1)
    n_dot_p = _dot(n, points)
    for i in point_like:
        pos = lights.position[i]
        height = n @ pos - n_dot_p                  # light's distance from the tangent plane
        scale = np.maximum(extent, max(float(np.abs(pos).max()), cam))
        tie |= np.abs(height) <= eps * scale
    return tie
