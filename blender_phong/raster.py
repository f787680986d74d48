"""A vectorised numpy rasteriser that samples pixel centres the way a ray tracer does.

Every pixel sample (window coordinates (i + ox, j + oy), origin bottom-left; (ox, oy) = (0.5,
0.5) is the pixel centre) is a ray from the camera. A triangle covers a sample when the ray hits
it, decided in camera space rather than with projected vertices, so a triangle crossing the near
plane (or reaching behind the camera) is still covered exactly where its visible part is:

- perspective: with camera-space vertices v0, v1, v2 and the pixel's ray direction d (d_z = −1),
  w_i = d · (v_j × v_k) (i, j, k cyclic) are the signed volumes of the tetrahedra (camera, edge jk,
  hit); b_i = w_i / Σ w is the exact 3D barycentric coordinate of the ray's hit with the triangle's
  plane, and depth = (N · v0) / Σ w with N = (v1 − v0) × (v2 − v0);
- orthographic: w_i are the 2D edge functions of the ray's origin in the camera's XY plane.

Either way w_i is an affine function of the window coordinates (x, y), and w_i = 0 is the
projected edge as a line on screen, so w_i / |∇w_i| is the signed screen distance to it in
pixels. The rasteriser stores those normalised edge functions per triangle (with the sign chosen
so the inside is positive and the hit is in front of the camera), enumerates each triangle's
candidate pixels inside its screen bounding box (the box of the triangle clipped to the near and
far planes), and keeps the nearest hit per pixel whose depth (planar, camera-space −z, as Cycles
clips) lies in [clip_start, clip_end].

Work is chunked over candidate (pixel, triangle) pairs, so memory stays bounded whatever the
triangle sizes; the only Python loop is over those chunks. The pieces: ``edge_functions`` (a
triangle on screen), ``edges`` (open edges, float32 uncertainty), ``tiles`` (the sweep of a
strip); the sweep, the screen boxes and the hits run on the evaluation's backend
(``backend.Backend``; numpy when none is given).

Output images are stored top row first: window row j is image row ``height − 1 − j``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from . import backend as backends
from . import tiles, transform
from .candidate_kinds import CandidateKind
from .edge_functions import hits_at, key_to_depth, pixel_rays, setup, weights
from .edges import edge_uncertainty, float32_pixels, open_edges
from .tolerances import EDGE_PIXELS, FLOAT32_POSITION_ULPS

#: The rasteriser's public names that live in its parts (imported from here by others).
__all__ = ["STRIP_PIXELS", "Extra", "Raster", "Soup", "View", "edge_uncertainty",
           "float32_pixels", "hits_at", "open_edges", "pixel_rays", "rasterize",
           "rasterize_rows", "soup", "strips", "threads", "view"]

#: Pixels per strip of rows: the rasteriser's and the shading's working set is bounded by one
#: strip (about 100 MB of temporaries), whatever the image size; strips run in parallel.
STRIP_PIXELS = 1 << 18

#: The most a triangle's screen box is padded for its edge band (pixels).
MAX_BAND_PAD = 4.0

#: The kinds of candidate the rasteriser finds (``Extra.kind``; ``candidate_kinds`` says what
#: each one is; the evaluation adds its own kinds).
BAND, BEHIND, DEPTH = CandidateKind.BAND, CandidateKind.BEHIND, CandidateKind.DEPTH


@dataclass
class Soup:
    """All triangles of a scene in world space, concatenated in object order.

    world : (m, 3, 3) float64, world-space corner positions, [triangle, corner, xyz]
    object : (m,) int64, index of the triangle's object in ``scene.objects``
    offsets : (k + 1,) int64, object o owns global triangles offsets[o] : offsets[o + 1]
    corner : (m, 3) int64, global vertex id of each corner (the object's vertex index plus the
        vertices of the objects before it): corners of one object with the same id, or the same
        object-space position, are one vertex, so triangles sharing two of them share an edge
    positions : (n, 3) float64, object-space positions of those vertices (for welding)
    """

    world: np.ndarray
    object: np.ndarray
    offsets: np.ndarray
    corner: np.ndarray | None = None
    positions: np.ndarray | None = None

    def __len__(self):
        return len(self.world)


def soup(objects):
    """Build a :class:`Soup` from :class:`blender_phong.scene.MeshObject` s (p_world = M p)."""
    worlds, ids, offsets, corners, positions = [], [], [0], [], []
    base = 0
    for o, ob in enumerate(objects):
        pw = transform.transform_points(ob.matrix_world, ob.positions)
        worlds.append(pw[ob.triangles])
        ids.append(np.full(len(ob.triangles), o, dtype=np.int64))
        offsets.append(offsets[-1] + len(ob.triangles))
        corners.append(np.asarray(ob.triangles, dtype=np.int64) + base)
        positions.append(np.asarray(ob.positions, dtype=np.float64))
        base += len(ob.positions)
    if not worlds:
        return Soup(np.zeros((0, 3, 3)), np.zeros(0, dtype=np.int64), np.zeros(1, np.int64),
                    np.zeros((0, 3), np.int64), np.zeros((0, 3)))
    return Soup(np.concatenate(worlds), np.concatenate(ids), np.asarray(offsets, np.int64),
                np.concatenate(corners), np.concatenate(positions))


@dataclass
class Extra:
    """The other hits a correct renderer may show at a pixel, besides the nearest hit
    (:class:`Raster`'s own triangle): one row per (pixel, candidate).

    pixel : (k,) int64, flat image index (row-major, top row first)
    triangle : (k,) int64, global triangle id, or −1 for the background
    barycentric : (k, 3) float64, the pixel ray's barycentrics on that triangle's plane (one may
        be slightly negative: the centre lies within the edge band outside it); 0 for background
    position : (k, 3) float64, world-space point of the ray on that plane (0 for background)
    kind : (k,) int8, BAND, BEHIND or DEPTH (see those constants)
    """

    pixel: np.ndarray
    triangle: np.ndarray
    barycentric: np.ndarray
    position: np.ndarray
    kind: np.ndarray

    def __len__(self):
        return len(self.pixel)


def _no_extra():
    return Extra(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 3)),
                 np.zeros((0, 3)), np.zeros(0, np.int8))


@dataclass
class Raster:
    """Per-sample result, every array (H, W, ...) top row first.

    triangle : (H, W) int64, global triangle id (index into the :class:`Soup`), −1 for none
    object : (H, W) int64, object index, −1 for none
    key : (H, W) float64, the hit's depth key (``edge_functions``; inf where none): its
        camera-space depth is :attr:`depth`, computed when asked (the shading needs none)
    persp : the camera is perspective (how a key becomes a depth)
    edge : (H, W) bool, the sample has other candidates besides its nearest hit (``extra``):
        it lies within the edge band of a triangle that is not hidden there
    extra : :class:`Extra`, those other candidates
    hit_pixel : (k,) int64, the covered samples (flat indices, ascending)
    hit_barycentric, hit_position : (k, 3) float64, their 3D barycentrics and world-space hit
        positions (the shading reads these; ``barycentric`` and ``position`` are the images)
    """

    triangle: np.ndarray
    object: np.ndarray
    key: np.ndarray
    persp: bool
    edge: np.ndarray
    hit_pixel: np.ndarray
    hit_barycentric: np.ndarray
    hit_position: np.ndarray
    extra: Extra = field(default_factory=_no_extra)

    @property
    def coverage(self):
        return self.triangle >= 0

    @property
    def depth(self):
        """(H, W) float64, camera-space depth of the hit (inf where none)."""
        return key_to_depth(self.key, self.persp)

    def _image(self, values):
        out = np.zeros((self.triangle.size, 3))
        out[self.hit_pixel] = values
        return out.reshape(self.triangle.shape + (3,))

    @property
    def barycentric(self):
        """(H, W, 3) float64, 3D barycentrics of the ray's hit (0 where none)."""
        return self._image(self.hit_barycentric)

    @property
    def position(self):
        """(H, W, 3) float64, world-space hit position (0 where none)."""
        return self._image(self.hit_position)



@dataclass
class View:
    """A :class:`Soup` as one camera sees it at one sample offset: the per-triangle set-up that
    every strip of rows shares (:func:`view`, then :func:`rasterize_rows`)."""

    camera: object
    tris: Soup
    width: int
    height: int
    ox: float
    oy: float
    persp: bool
    coef: np.ndarray            # (m, 12) normalised edge functions and depth key
    grad: np.ndarray            # (m, 3) |∇w_i|
    weights: np.ndarray         # (m, 9) barycentric weights (edge_functions.weights)
    ok: np.ndarray              # (m,) bool, a triangle with a proper screen projection
    ids: np.ndarray             # (n,) the live triangles (in the clip slab, on screen)
    i0: np.ndarray              # (n,) pixel boxes of the live triangles, window columns and
    i1: np.ndarray              # rows, inclusive, clipped to the image
    j0: np.ndarray
    j1: np.ndarray
    uncertainty: np.ndarray     # (m,) edge_uncertainty
    widest: np.ndarray          # (m,) the widest band a triangle can have
    open_edges: np.ndarray      # (m, 3) bool
    depth_tie: float            # BU: hits closer in depth than this are a tie
    key_lo: float
    key_hi: float
    backend: backends.Backend = backends.NUMPY   # where the sweep and the hits run


#: Below this many triangles the per-triangle set-up of a view runs on one thread.
_PARALLEL_SETUP = 20_000


def _triangles_setup(camera, world, ox, oy, backend):
    """The per-triangle part of :func:`view` for world corners (k, 3, 3): a tuple of (k, ...)
    arrays (coef, grad, weights, ok, i0, i1, j0, j1, live, uncertainty, widest). Each
    triangle's rows depend on that triangle alone, so chunks of triangles may run on
    threads."""
    width, height = transform.image_size(camera)
    persp = camera.type == "PERSP"
    k = len(world)
    C_inv = transform.camera_inverse(camera.matrix_world)
    cam = transform.transform_points(C_inv, world.reshape(-1, 3)).reshape(k, 3, 3)
    coef, grad, ok = setup(camera, cam)
    _, ux, u0, uy, v0 = pixel_rays(camera)
    xmin, xmax, ymin, ymax, inside_slab = backend.bounds(cam, persp, ux, u0, uy, v0,
                                                         camera.clip_start, camera.clip_end)
    uncertainty = edge_uncertainty(camera, world)
    # box padding: the widest band a triangle can have, at its nearest (clipped) depth; capped,
    # since a wider band only matters along the edge, which lies inside the box anyway
    nearest = np.maximum(-cam[:, :, 2].max(axis=1), camera.clip_start)
    widest = uncertainty / nearest if persp else uncertainty
    pad = np.clip(widest, EDGE_PIXELS, MAX_BAND_PAD) + 1e-9
    with np.errstate(invalid="ignore"):
        i0 = np.ceil(np.clip(xmin - ox - pad, -1, width)).astype(np.int64)
        i1 = np.floor(np.clip(xmax - ox + pad, -1, width)).astype(np.int64)
        j0 = np.ceil(np.clip(ymin - oy - pad, -1, height)).astype(np.int64)
        j1 = np.floor(np.clip(ymax - oy + pad, -1, height)).astype(np.int64)
    i0, j0 = np.maximum(i0, 0), np.maximum(j0, 0)
    i1, j1 = np.minimum(i1, width - 1), np.minimum(j1, height - 1)
    live = ok & inside_slab & (i1 >= i0) & (j1 >= j0)
    return coef, grad, weights(coef, grad), ok, i0, i1, j0, j1, live, uncertainty, widest


def view(camera, tris, offset=(0.5, 0.5), workers=1, backend=None):
    """The :class:`View` of ``tris`` by ``camera`` for samples at ``offset`` in each pixel.

    workers : threads for the per-triangle set-up (numpy releases the GIL in its loops); the
        result is the same for any number
    backend : a ``backend.Backend`` for the screen boxes, the sweep and the hits (numpy when
        None)
    """
    backend = backends.NUMPY if backend is None else backend
    width, height = transform.image_size(camera)
    ox, oy = float(offset[0]), float(offset[1])
    persp = camera.type == "PERSP"
    m = len(tris)
    parts = max(1, min(int(workers), m // _PARALLEL_SETUP))
    if parts > 1:
        from concurrent.futures import ThreadPoolExecutor

        cuts = np.linspace(0, m, parts + 1).astype(np.int64)
        with ThreadPoolExecutor(max_workers=parts) as pool:
            chunks = list(pool.map(lambda c: _triangles_setup(camera, tris.world[c[0]:c[1]],
                                                              ox, oy, backend),
                                   zip(cuts[:-1], cuts[1:])))
        got = [np.concatenate(arrays) for arrays in zip(*chunks)]
    else:
        got = _triangles_setup(camera, tris.world, ox, oy, backend)
    coef, grad, weight, ok, i0, i1, j0, j1, live, uncertainty, widest = got
    ids = np.flatnonzero(live)
    if persp:      # key = −1/depth grows with depth, so the slab is a key interval
        key_lo, key_hi = -1.0 / camera.clip_start, -1.0 / camera.clip_end
    else:
        key_lo, key_hi = camera.clip_start, camera.clip_end
    # two hits closer in depth than float32 can tell apart are a tie (each placed to a few ulps)
    magnitude = max(float(np.abs(tris.world).max()) if m else 0.0,
                    float(np.abs(camera.matrix_world[:3, 3]).max()))
    depth_tie = 2 * FLOAT32_POSITION_ULPS * float(np.finfo(np.float32).eps) * magnitude
    return View(camera, tris, width, height, ox, oy, persp, coef, grad, weight,
                ok, ids, i0[ids], i1[ids], j0[ids], j1[ids], uncertainty, widest,
                open_edges(tris, coef, ok), depth_tie, key_lo, key_hi, backend)


def threads():
    """Worker threads for the strips and the per-triangle set-up: ``$PHONG_STUDY_THREADS``,
    else one per core (numpy releases the GIL inside its loops, so strips run in parallel)."""
    env = os.environ.get("PHONG_STUDY_THREADS", "")
    if env.strip().isdigit() and int(env) >= 1:
        return int(env)
    return max(1, min(os.cpu_count() or 1, 8))


def strips(view, pixels=None):
    """Image row ranges [(r0, r1), ...] of about ``pixels`` (default ``STRIP_PIXELS``) pixels
    each, top to bottom."""
    pixels = STRIP_PIXELS if pixels is None else pixels
    rows = max(1, pixels // max(view.width, 1))
    return [(r, min(r + rows, view.height)) for r in range(0, view.height, rows)]


def rasterize(camera, tris, offset=(0.5, 0.5), progress=None, backend=None):
    """Rasterise a :class:`Soup` as seen by ``camera``: the whole image as one strip.

    offset : (ox, oy), where inside each pixel the sample lies (window units; (0.5, 0.5) is the
        centre, as Cycles samples with a 0.01-wide filter)
    progress : optional callable(done, total) over candidate pairs
    backend : as for :func:`view`
    returns : :class:`Raster`
    """
    v = view(camera, tris, offset, backend=backend)
    return rasterize_rows(v, 0, v.height, progress)


def rasterize_rows(view, r0, r1, progress=None):
    """Rasterise image rows r0 … r1 − 1 (top row first) of a :class:`View`.

    returns : :class:`Raster` with (r1 − r0, width) arrays; ``extra.pixel`` are flat indices of
        the whole image

    Besides the nearest hit, every sample within the edge band of a triangle gets the other
    hits a correct renderer may produce there (``Raster.extra``): each triangle whose band it
    lies in and that is not hidden, and what lies behind them where a ray moved within the band
    can get past them all (the nearest *robust* hit, a triangle covering the sample by more
    than the band, or the background). Hidden means behind the robust hit, or behind an object
    whose band triangles at the sample have only closed edges (see :func:`open_edges`) near
    it: such an object covers the whole band, as a watertight renderer's mesh does.
    """
    npix = (r1 - r0) * view.width
    state = tiles.State(zkey=np.full(npix, np.inf), winner=np.full(npix, -1, dtype=np.int64))
    view.backend.sweep(view, tiles.boxes(view, r0, r1), state, r0, progress)
    return _finish(state, view, r0, r1)


def _finish(state, view, r0, r1):
    """The nearest hit per pixel of rows r0 … r1 − 1, its barycentrics, and the other
    candidates (Raster)."""
    tris, persp = view.tris, view.persp
    width = view.width
    npix = (r1 - r0) * width
    zkey, winner = state.zkey.copy(), state.winner.copy()
    parts = _band_candidates(state, view, npix, zkey, winner) if state.near_pix else []
    if state.tie_pix:
        parts.append(_depth_ties(state, view, zkey, winner))
    extra, edge = _no_extra(), np.zeros(npix, dtype=bool)
    if parts:
        extra = _extra(view, r0, winner, *(np.concatenate(a) for a in zip(*parts)))
        edge[extra.pixel - r0 * width] = True

    covered = np.flatnonzero(winner >= 0)
    tri = winner[covered]
    bary, position = view.backend.hits(view.weights, tris.world, tri, covered + r0 * width,
                                       width, view.height, view.ox, view.oy)
    obj = np.full(npix, -1, dtype=np.int64)
    obj[covered] = tris.object[tri]
    shape = (r1 - r0, width)
    return Raster(triangle=winner.reshape(shape), object=obj.reshape(shape),
                  key=zkey.reshape(shape), persp=persp, edge=edge.reshape(shape),
                  hit_pixel=covered, hit_barycentric=bary, hit_position=position,
                  extra=extra)


def _band_candidates(state, view, npix, zkey, winner):
    """The band pairs of a strip (``state.near_*``): the nearest hit where a band triangle that
    covers the sample is nearer than the robust one (``zkey``, ``winner`` in place), and the
    BAND and BEHIND candidates as [(pixel, triangle, kind)] parts."""
    tris, persp, depth_tie = view.tris, view.persp, view.depth_tie
    zrobust, robust = state.zkey, state.winner
    npx, ntri = np.concatenate(state.near_pix), np.concatenate(state.near_tri)
    nk, nhit = np.concatenate(state.near_key), np.concatenate(state.near_hit)
    nopen = np.concatenate(state.near_open)
    nd = key_to_depth(nk, persp)
    # a band pair counts where it is not hidden behind the nearest robust hit (depth ties
    # up to float32 noise count: a mesh's neighbours meet at equal depth)
    visible = nd <= key_to_depth(zrobust[npx], persp) + depth_tie
    npx, ntri, nk, nd, nhit, nopen = (a[visible] for a in
                                      (npx, ntri, nk, nd, nhit, nopen))
    # the nearest hit: the robust one, unless a band triangle that covers the sample is
    # nearer
    hp, hk, ht = npx[nhit], nk[nhit], ntri[nhit]
    np.minimum.at(zkey, hp, hk)
    won = hk <= zkey[hp]
    winner[hp[won]] = ht[won]
    # What a ray moved within the band can reach: an object all of whose band triangles
    # here have only closed edges near the sample covers the whole band (watertight), so
    # nothing behind it shows: it blocks at its farthest band triangle. Without such an
    # object, the robust hit (or the background) behind the band is reachable too.
    objects = len(tris.offsets)
    group, ginv = np.unique(npx * objects + tris.object[ntri], return_inverse=True)
    ginv = ginv.reshape(-1)
    g_open = np.zeros(len(group), dtype=bool)
    np.logical_or.at(g_open, ginv, nopen)
    g_far = np.full(len(group), -np.inf)
    np.maximum.at(g_far, ginv, nd)
    blocker = np.full(npix, np.inf)
    closed = ~g_open
    np.minimum.at(blocker, group[closed] // objects, g_far[closed])
    reach = nd <= blocker[npx] + depth_tie
    behind_px = np.unique(npx[~np.isfinite(blocker[npx])])
    return [(npx[reach], ntri[reach], np.full(int(reach.sum()), BAND, np.int8)),
            (behind_px, robust[behind_px], np.full(len(behind_px), BEHIND, np.int8))]


def _depth_ties(state, view, zkey, winner):
    """The DEPTH candidates of a strip: robust hits within float32 depth noise of the final
    nearest hit, as one (pixel, triangle, kind) part.

    The robust winner of a pixel (``state.winner``) is one of them where a band hit took its
    place: added here from the z-buffer, since the compiled sweep leaves each pixel's robust
    winner out of ``state.tie_*`` (the numpy sweep's rows hold it already: the same pair
    twice, which ``_extra`` keeps once)."""
    persp, depth_tie = view.persp, view.depth_tie
    replaced = np.flatnonzero((state.winner >= 0) & (state.winner != winner))
    tpx = np.concatenate(state.tie_pix + [replaced])
    ttri = np.concatenate(state.tie_tri + [state.winner[replaced]])
    td = np.concatenate(state.tie_depth + [key_to_depth(state.zkey[replaced], persp)])
    tie = (ttri != winner[tpx]) & (td <= key_to_depth(zkey[tpx], persp) + depth_tie)
    return tpx[tie], ttri[tie], np.full(int(tie.sum()), DEPTH, np.int8)


def _extra(view, r0, winner, cand_px, cand_tri, cand_kind):
    """:class:`Extra` of a strip starting at image row r0: the candidates (strip pixels) other
    than the nearest hit, each (pixel, triangle) once, with their hits."""
    tris, width = view.tris, view.width
    keep = cand_tri != winner[cand_px]
    cand_px, cand_tri, cand_kind = cand_px[keep], cand_tri[keep], cand_kind[keep]
    pair = cand_px * (len(tris) + 1) + (cand_tri + 1)
    _, first = np.unique(pair, return_index=True)
    cand_px, cand_tri, cand_kind = cand_px[first], cand_tri[first], cand_kind[first]
    bary = np.zeros((len(cand_px), 3))
    pos = np.zeros((len(cand_px), 3))
    tri_c = cand_tri >= 0
    if tri_c.any():
        bary[tri_c], pos[tri_c] = view.backend.hits(view.weights, tris.world, cand_tri[tri_c],
                                                    cand_px[tri_c] + r0 * width, width,
                                                    view.height, view.ox, view.oy)
    return Extra(cand_px + r0 * width, cand_tri, bary, pos, cand_kind)
