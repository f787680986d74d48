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

from . import accel, lighting, raster, transform
from .lighting import Terms, dot, normalize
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


def prepare(scene, slips=None):
    """Build :class:`Geometry` from a :class:`blender_phong.scene.Scene` (``slips``: a
    mistakes.Slips whose ``normals_by_model`` takes corner normals to world space by M)."""
    soup = raster.soup(scene.objects)
    fns, cns, mats = [], [], []
    for ob in scene.objects:
        fn = normalize(transform.face_normals(ob.matrix_world, ob.positions, ob.triangles))
        # Degenerate means "stored without a direction", judged where Blender stores it (object
        # space, float32): (M⁻¹)ᵀ of a large uniform scale shrinks every normal, and a 1e7 scale
        # would otherwise turn all of them into face normals.
        stored = ob.corner_normals
        degenerate = (dot(stored, stored) < DEGENERATE_NORMAL_SQ)[..., None]
        if slips and slips.normals_by_model:
            cn = normalize(stored @ ob.matrix_world[:3, :3].T)
        else:
            cn = normalize(transform.transform_normals(ob.matrix_world, stored))
        fns.append(fn)
        cns.append(np.where(degenerate, fn[:, None, :], cn))
        mats.append(ob.triangle_materials)
    if not fns:
        return Geometry(soup, np.zeros((0, 3)), np.zeros((0, 3, 3)), np.zeros(0, np.int64))
    return Geometry(soup, np.concatenate(fns), np.concatenate(cns), np.concatenate(mats))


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


def _empty_terms(n):
    return Terms(np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)))


@dataclass
class Shaded:
    """The formula at a list of hits (:func:`shade_hits`).

    terms : Terms, each (k, 3)
    counts : lighting evaluations {"triangles", "corners", "pixels"}
    ties : (k,) bool, hits at a float32 terminator tie (per-pixel mode only)
    variant_of : (v,) int64, for each tie variant the hit it belongs to
    variants : Terms, each (v, 3): the terms with the lit test of one or more tied lights
        flipped, one row per variant
    """

    terms: Terms
    counts: dict
    ties: np.ndarray
    variant_of: np.ndarray
    variants: Terms


def shade_pixels(scene, geom, rast, lights=None):
    """Shade every covered sample of a :class:`raster.Raster`.

    lights : lighting.LightArrays (packed from ``scene.lights`` when None)
    returns : (Terms with each term (H, W, 3), zero where nothing is hit,
               dict of lighting evaluations {"triangles", "corners", "pixels"})
    """
    h, w = rast.triangle.shape
    tri_img = rast.triangle.reshape(-1)
    covered = rast.hit_pixel
    got = shade_hits(scene, geom, tri_img[covered], rast.hit_barycentric, rast.hit_position,
                     lights, variants=False)
    out = _empty_terms(h * w)
    for name in ("ambient", "diffuse", "specular"):
        getattr(out, name)[covered] = getattr(got.terms, name)
    return Terms(*(x.reshape(h, w, 3) for x in (out.ambient, out.diffuse, out.specular))), \
        got.counts


def shade_hits(scene, geom, tri, bary, points, lights=None, variants=True, slips=None):
    """The formula at hits given as flat arrays, each with its triangle's material and mode.

    tri : (k,) int64 global triangle ids; bary : (k, 3) barycentrics; points : (k, 3) world
    lights : lighting.LightArrays (packed from ``scene.lights`` when None)
    variants : also shade the terminator-tie variants (see :func:`terminator_ties`)
    slips : optional mistakes.Slips, a student's mistake (the numpy path then)
    returns : :class:`Shaded`
    """
    if lights is None:
        lights = lighting.pack_lights(scene.lights)
    k = len(tri)
    mat_of = geom.material[tri]
    out = _empty_terms(k)
    counts = {"triangles": 0, "corners": 0, "pixels": 0}
    ties = np.zeros(k, dtype=bool)
    variant_of, variant_terms = [], []
    fast = accel.enabled() and not slips
    for mi, material in enumerate(scene.materials):
        sel = np.flatnonzero(mat_of == mi)
        if not len(sel):
            continue
        whole = len(sel) == k              # one material for every hit: no gathers
        t = tri if whole else tri[sel]
        b = bary if whole else bary[sel]
        if material.shading == "phong":
            p = points if whole else points[sel]
            want_ties = float(np.max(material.specular)) > 0
            if fast:
                *got, n, e, tied = accel.phong_pixels(
                    scene.camera, geom, t, b, p, material, lights,
                    tie_scale(scene.camera) if want_ties else None)
                terms = Terms(*got)
            else:
                n, e = phong_normals(scene.camera, geom, t, b, p, slips)
                terms = lighting.shade_material(p, n, e, material, lights, unit=True,
                                                slips=slips)
                tied = terminator_ties(scene.camera, p, n, lights) if want_ties else None
            if want_ties:
                at = np.flatnonzero(tied.any(axis=1))
                ties[sel[at]] = True
                if variants and len(at):
                    for rows, flip in _flips(tied[at]):
                        q = at[rows]
                        variant_of.append(sel[q])
                        variant_terms.append(lighting.shade_material(
                            p[q], n[q], e[q], material, lights, flip=flip, unit=True,
                            slips=slips))
            counts["pixels"] += len(sel)
        else:
            used = np.zeros(len(geom.material), dtype=bool)
            used[t] = True
            used = np.flatnonzero(used)
            lookup = np.zeros(len(geom.material), dtype=np.int64)
            lookup[used] = np.arange(len(used))
            if material.shading == "flat":
                per_tri = _flat(scene.camera, geom, used, material, lights, slips)
                if fast:
                    terms = Terms(*accel.take_rows(lookup, t, per_tri))
                else:
                    terms = Terms(*(x[lookup[t]] for x in (per_tri.ambient, per_tri.diffuse,
                                                           per_tri.specular)))
                counts["triangles"] += len(used)
            else:
                per_corner = _gouraud(scene.camera, geom, used, material, lights, slips)
                c = lookup[t]
                if fast:
                    terms = Terms(*accel.gouraud_mix(c, b, per_corner))
                else:
                    terms = Terms(*(b[:, 0, None] * x[c, 0] + b[:, 1, None] * x[c, 1]
                                    + b[:, 2, None] * x[c, 2] for x in
                                    (per_corner.ambient, per_corner.diffuse,
                                     per_corner.specular)))
                counts["corners"] += 3 * len(used)
        if whole:
            out = terms
        else:
            out.ambient[sel] = terms.ambient
            out.diffuse[sel] = terms.diffuse
            out.specular[sel] = terms.specular
    if variant_of:
        vof = np.concatenate(variant_of)
        vterms = Terms(*(np.concatenate([getattr(v, name) for v in variant_terms])
                         for name in ("ambient", "diffuse", "specular")))
    else:
        vof, vterms = np.zeros(0, np.int64), _empty_terms(0)
    return Shaded(out, counts, ties, vof, vterms)


#: More tied lights than this at one point: only "all flipped" and each one alone are tried
#: (2^k combinations would explode; a point in several lights' planes at once is rare).
_MAX_TIE_SUBSETS = 3


def _flips(tied):
    """Flip masks for tie points: yields (rows, flip (len(rows), lights) bool), every
    non-empty subset of each point's tied lights."""
    patterns, inverse = np.unique(tied, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    for g, pattern in enumerate(patterns):
        rows = np.flatnonzero(inverse == g)
        tied_lights = np.flatnonzero(pattern)
        n = len(tied_lights)
        if n <= _MAX_TIE_SUBSETS:
            subsets = [[tied_lights[j] for j in range(n) if s >> j & 1]
                       for s in range(1, 1 << n)]
        else:
            subsets = [list(tied_lights)] + [[light] for light in tied_lights]
        for subset in subsets:
            flip = np.zeros((len(rows), len(pattern)), dtype=bool)
            flip[:, subset] = True
            yield rows, flip


def _flat(camera, geom, tris, material, lights, slips=None):
    """One evaluation per triangle in ``tris`` → Terms (k, 3)."""
    world = geom.soup.world[tris]
    if slips and slips.flat_first_corner and material.flat_at == "centroid":
        points = world[:, 0]
        normals = geom.corner_normal[tris, 0]
    elif material.flat_at == "provoking":
        points = world[:, 2]
        normals = geom.corner_normal[tris, 2]
    else:
        points = world.mean(axis=1)
        normals = geom.face_normal[tris]
    return lighting.shade_material(points, normals, eye_vectors(camera, points, slips),
                                   material, lights, unit=True, slips=slips)


def _gouraud(camera, geom, tris, material, lights, slips=None):
    """One evaluation per corner of the triangles in ``tris`` → Terms (k, 3, 3)."""
    points = geom.soup.world[tris]
    return lighting.shade_material(points, geom.corner_normal[tris],
                                   eye_vectors(camera, points, slips), material, lights,
                                   unit=True, slips=slips)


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
