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
the camera's +Z axis for an orthographic one (both in ``hit_vectors``). The formula's hot calls run
on the evaluation's backend (``backend.Backend``: numpy when none is given).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import backend as backends
from . import lighting, mistakes, raster, transform
from .hit_vectors import eye_vectors
from .lighting import Terms, dot, normalize
from .tolerances import DEGENERATE_NORMAL_SQ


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


def prepare(scene, slips=None, soup=None):
    """Build :class:`Geometry` from a :class:`blender_phong.scene.Scene` (``slips``: a
    mistakes.Slips whose ``normals_by_model`` takes corner normals to world space by M;
    ``soup``: the scene's ``raster.soup``, when made already)."""
    soup = raster.soup(scene.objects) if soup is None else soup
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


def shade_pixels(scene, geom, rast, lights=None, backend=None):
    """Shade every covered sample of a :class:`raster.Raster`.

    lights : lighting.LightArrays (packed from ``scene.lights`` when None)
    backend : a ``backend.Backend`` (numpy when None)
    returns : (Terms with each term (H, W, 3), zero where nothing is hit,
               dict of lighting evaluations {"triangles", "corners", "pixels"})
    """
    h, w = rast.triangle.shape
    tri_img = rast.triangle.reshape(-1)
    covered = rast.hit_pixel
    got = shade_hits(scene, geom, tri_img[covered], rast.hit_barycentric, rast.hit_position,
                     lights, variants=False, backend=backend)
    out = _empty_terms(h * w)
    for name in ("ambient", "diffuse", "specular"):
        getattr(out, name)[covered] = getattr(got.terms, name)
    return Terms(*(x.reshape(h, w, 3) for x in (out.ambient, out.diffuse, out.specular))), \
        got.counts


def shade_hits(scene, geom, tri, bary, points, lights=None, variants=True, slips=None,
               backend=None):
    """The formula at hits given as flat arrays, each with its triangle's material and mode.

    tri : (k,) int64 global triangle ids; bary : (k, 3) barycentrics; points : (k, 3) world
    lights : lighting.LightArrays (packed from ``scene.lights`` when None)
    variants : also shade the terminator-tie variants (see :func:`hit_vectors.terminator_ties`)
    slips : optional mistakes.Slips, a student's mistake (the numpy backend then)
    backend : a ``backend.Backend`` (numpy when None)
    returns : :class:`Shaded`
    """
    if lights is None:
        lights = lighting.pack_lights(scene.lights)
    if mistakes.active(slips):
        backend = backends.NumpyBackend("numpy (a student's mistake)", slips)
    elif backend is None:
        backend = backends.NUMPY
    k = len(tri)
    mat_of = geom.material[tri]
    out = _empty_terms(k)
    counts = {"triangles": 0, "corners": 0, "pixels": 0}
    ties = np.zeros(k, dtype=bool)
    variant_of, variant_terms = [], []
    for mi, material in enumerate(scene.materials):
        sel = np.flatnonzero(mat_of == mi)
        if not len(sel):
            continue
        whole = len(sel) == k              # one material for every hit: no gathers
        t = tri if whole else tri[sel]
        b = bary if whole else bary[sel]
        if material.shading == "phong":
            p = points if whole else points[sel]
            terms, tied_at, variant_rows = _per_pixel(scene, geom, t, b, p, material, lights,
                                                      variants, slips, backend)
            ties[sel[tied_at]] = True
            for rows, vterms in variant_rows:
                variant_of.append(sel[rows])
                variant_terms.append(vterms)
            counts["pixels"] += len(sel)
        else:
            terms, key, evaluations = _per_vertex(scene, geom, t, b, material, lights, slips,
                                                  backend)
            counts[key] += evaluations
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


def _per_pixel(scene, geom, t, b, p, material, lights, variants, slips, backend):
    """Phong mode for one material's hits: (terms, the hits at a terminator tie, [(rows,
    variant terms)] for the tie variants when ``variants``)."""
    want_ties = float(np.max(material.specular)) > 0
    terms, n, e, tied = backend.phong_pixels(scene.camera, geom, t, b, p, material, lights,
                                             want_ties)
    if not want_ties:
        return terms, np.zeros(0, np.int64), []
    at = np.flatnonzero(tied.any(axis=1))
    rows_terms = []
    if variants and len(at):
        for rows, flip in _flips(tied[at]):
            q = at[rows]
            rows_terms.append((q, lighting.shade_material(
                p[q], n[q], e[q], material, lights, flip=flip, unit=True, slips=slips)))
    return terms, at, rows_terms


def _per_vertex(scene, geom, t, b, material, lights, slips, backend):
    """Flat or Gouraud mode for one material's hits: (terms, the counts' key, its lighting
    evaluations)."""
    used = np.zeros(len(geom.material), dtype=bool)
    used[t] = True
    used = np.flatnonzero(used)
    lookup = np.zeros(len(geom.material), dtype=np.int64)
    lookup[used] = np.arange(len(used))
    if material.shading == "flat":
        per_tri = _flat(scene.camera, geom, used, material, lights, slips, backend)
        return backend.take_rows(lookup, t, per_tri), "triangles", len(used)
    per_corner = _gouraud(scene.camera, geom, used, material, lights, slips, backend)
    return backend.gouraud_mix(lookup[t], b, per_corner), "corners", 3 * len(used)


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


def _flat(camera, geom, tris, material, lights, slips, backend):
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
    return backend.shade_material(points, normals, eye_vectors(camera, points, slips),
                                  material, lights)


def _gouraud(camera, geom, tris, material, lights, slips, backend):
    """One evaluation per corner of the triangles in ``tris`` → Terms (k, 3, 3)."""
    points = geom.soup.world[tris]
    return backend.shade_material(points, geom.corner_normal[tris],
                                  eye_vectors(camera, points, slips), material, lights)
