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
triangle sizes; the only Python loop is over those chunks.

Output images are stored top row first: window row j is image row ``height − 1 − j``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from . import accel, transform
from .tolerances import EDGE_PIXELS, FLOAT32_EDGE_ULPS, FLOAT32_POSITION_ULPS, RASTER_EPS

#: Grid cells (pixel × triangle candidates) tested per batch: ~ 100 bytes of temporaries each,
#: so ~ 50 MB per batch, large enough that numpy's per-call overhead is negligible.
CHUNK = 1 << 19

#: Pixels per strip of rows: the rasteriser's and the shading's working set is bounded by one
#: strip (about 100 MB of temporaries), whatever the image size; strips run in parallel.
STRIP_PIXELS = 1 << 18

#: The most a triangle's screen box is padded for its edge band (pixels).
MAX_BAND_PAD = 4.0

#: Why a candidate is one (``Extra.kind``; the evaluation adds its own kinds after these):
#: a triangle whose edge band holds the sample; what lies behind when a ray moved within the
#: band gets past every band triangle (the nearest robust hit, or the background); a robust
#: hit within float32 depth noise of the nearest one (surfaces crossing or touching).
BAND, BEHIND, DEPTH = 1, 2, 6

#: Triangles whose projected edge has a screen gradient below this (per pixel) are edge-on
#: slivers that cover no pixel centre; skipping them avoids dividing by ~0.
_MIN_GRADIENT = 1e-300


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
    corner: np.ndarray = None
    positions: np.ndarray = None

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
    depth : (H, W) float64, camera-space depth of the hit (inf where none)
    edge : (H, W) bool, the sample has other candidates besides its nearest hit (``extra``):
        it lies within the edge band of a triangle that is not hidden there
    extra : :class:`Extra`, those other candidates
    hit_pixel : (k,) int64, the covered samples (flat indices, ascending)
    hit_barycentric, hit_position : (k, 3) float64, their 3D barycentrics and world-space hit
        positions (the shading reads these; ``barycentric`` and ``position`` are the images)
    """

    triangle: np.ndarray
    object: np.ndarray
    depth: np.ndarray
    edge: np.ndarray
    hit_pixel: np.ndarray
    hit_barycentric: np.ndarray
    hit_position: np.ndarray
    extra: Extra = field(default_factory=_no_extra)

    @property
    def coverage(self):
        return self.triangle >= 0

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


def pixel_rays(camera):
    """Affine map from window coordinates to the camera-space ray, from P and D.

    Returns (perspective, ux, u0, uy, v0): the ray through window (x, y) has direction
    (ux x + u0, uy y + v0, −1) for a perspective camera, or origin (ux x + u0, uy y + v0, 0) and
    direction (0, 0, −1) for an orthographic one.
    """
    w, h = transform.image_size(camera)
    P = transform.P_matrix(camera)
    persp = camera.type == "PERSP"
    # window → NDC: ndc = 2 x / w − 1; NDC → camera: invert P's x row at z = −1 (persp) or for
    # any z (ortho)
    ux, uy = 2.0 / (w * P[0, 0]), 2.0 / (h * P[1, 1])
    if persp:
        u0, v0 = (P[0, 2] - 1.0) / P[0, 0], (P[1, 2] - 1.0) / P[1, 1]
    else:
        u0, v0 = (-1.0 - P[0, 3]) / P[0, 0], (-1.0 - P[1, 3]) / P[1, 1]
    return persp, ux, u0, uy, v0


def _setup(camera, cam):
    """Per-triangle coefficients from camera-space corners cam (m, 3, 3).

    Returns (coef (m, 12), grad (m, 3), ok (m,)):
    coef[:, 3i:3i+3] = (a, b, c) of the normalised edge function, signed pixel distance
        a x + b y + c ≥ 0 inside; coef[:, 9:12] the depth key k(x, y), affine, smaller = nearer
        (perspective: −1/depth, orthographic: depth);
    grad: |∇w_i| per edge, to recover barycentrics b_i ∝ grad_i · distance_i.
    """
    persp, ux, u0, uy, v0 = pixel_rays(camera)
    v = [cam[:, k] for k in range(3)]
    A, B, C = np.empty((3, len(cam))), np.empty((3, len(cam))), np.empty((3, len(cam)))
    for i in range(3):
        vj, vk = v[(i + 1) % 3], v[(i + 2) % 3]
        if persp:
            E = np.cross(vj, vk)
            A[i], B[i] = E[:, 0] * ux, E[:, 1] * uy
            C[i] = E[:, 0] * u0 + E[:, 1] * v0 - E[:, 2]
        else:
            e = vk - vj
            A[i], B[i] = -ux * e[:, 1], uy * e[:, 0]
            C[i] = vj[:, 0] * vk[:, 1] - vj[:, 1] * vk[:, 0] - u0 * e[:, 1] + v0 * e[:, 0]
    if persp:
        N = np.cross(v[1] - v[0], v[2] - v[0])
        nd0 = np.sum(N * v[0], axis=1)       # N·v0: which side of the plane the camera is on
        sign = np.sign(nd0)
        with np.errstate(divide="ignore", invalid="ignore"):
            # Σw / (N·v0) = 1 / depth; the key −1/depth is smaller for nearer hits
            key = -np.stack([A.sum(0), B.sum(0), C.sum(0)], axis=1) / nd0[:, None]
    else:
        S = C.sum(0)                          # Σw is constant: twice the signed screen area
        sign = np.sign(S)
        z = -cam[:, :, 2]                     # depth of each corner
        with np.errstate(divide="ignore", invalid="ignore"):
            key = np.stack([(A * z.T).sum(0), (B * z.T).sum(0), (C * z.T).sum(0)],
                           axis=1) / S[:, None]
    grad = np.hypot(A, B)                     # (3, m)
    ok = (sign != 0) & np.all(grad > _MIN_GRADIENT, axis=0) & np.all(np.isfinite(key), axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(ok, sign, 0.0) / np.where(ok, grad, 1.0)
    coef = np.empty((len(cam), 12))
    for i in range(3):
        coef[:, 3 * i] = A[i] * scale[i]
        coef[:, 3 * i + 1] = B[i] * scale[i]
        coef[:, 3 * i + 2] = C[i] * scale[i]
    coef[:, 9:] = np.where(ok[:, None], key, 0.0)
    return coef, grad.T.copy(), ok


def _key_to_depth(key, persp):
    """Depth from a depth key (inf stays inf: no hit)."""
    if persp:
        with np.errstate(divide="ignore"):
            return np.where(np.isinf(key), np.inf, -1.0 / key)
    return key


def _bounds(camera, cam):
    """Screen bounding boxes (xmin, xmax, ymin, ymax), each (m,), of the triangles clipped to
    clip_start ≤ depth ≤ clip_end, and a mask of triangles with anything left after clipping.

    The clipped polygon's vertices are the corners inside the slab plus the points where edges
    cross either plane; the box of their projections bounds every ray hit in the slab.
    """
    persp, ux, u0, uy, v0 = pixel_rays(camera)
    near, far = camera.clip_start, camera.clip_end
    if accel.enabled():
        return accel.bounds(cam, persp, ux, u0, uy, v0, near, far)
    depth = -cam[:, :, 2]                                    # (m, 3)
    pts, valid = [cam], [(depth >= near) & (depth <= far)]
    for plane in (near, far):
        for i in range(3):
            a, b = cam[:, i], cam[:, (i + 1) % 3]
            da, db = depth[:, i], depth[:, (i + 1) % 3]
            with np.errstate(divide="ignore", invalid="ignore"):
                t = (plane - da) / (db - da)
            crosses = (da - plane) * (db - plane) < 0
            t = np.where(crosses, t, 0.0)
            pts.append((a + t[:, None] * (b - a))[:, None, :])
            valid.append(crosses[:, None])
    pts = np.concatenate(pts, axis=1)                        # (m, 9, 3)
    valid = np.concatenate(valid, axis=1)                    # (m, 9)
    if persp:
        d = np.maximum(-pts[..., 2], near * 0.5)             # valid points have depth ≥ near
        x = (pts[..., 0] / d - u0) / ux
        y = (pts[..., 1] / d - v0) / uy
    else:
        x = (pts[..., 0] - u0) / ux
        y = (pts[..., 1] - v0) / uy
    big = np.inf
    xmin = np.where(valid, x, big).min(1)
    xmax = np.where(valid, x, -big).max(1)
    ymin = np.where(valid, y, big).min(1)
    ymax = np.where(valid, y, -big).max(1)
    return xmin, xmax, ymin, ymax, valid.any(1)


def _grid_sizes(limit):
    """Grid sizes 1, 2, 3, 4, 5, 6, 7, 8, 10, 12, 14, 16, 20, ... (≤ 25 % padding) up to limit."""
    sizes = {1, 2, 3}
    k = 1
    while (1 << k) < limit:
        sizes.update(((1 << k) * q) // 4 for q in (4, 5, 6, 7))
        k += 1
    sizes.add(1 << k)
    return np.array(sorted(sizes), dtype=np.int64)


_SIZES = _grid_sizes(1 << 16)


def _grid_size(n):
    """Round box sizes n (array) up to the nearest grid size (n itself above the table)."""
    idx = np.searchsorted(_SIZES, n)
    return np.where(idx < len(_SIZES), _SIZES[np.minimum(idx, len(_SIZES) - 1)], n)


@dataclass
class _State:
    """What the tiles accumulate: the nearest *robust* hit per pixel (the sample lies inside
    the triangle by more than its edge band) and every (pixel, triangle) pair within the band."""

    zkey: np.ndarray
    winner: np.ndarray
    near_pix: list = field(default_factory=list)
    near_tri: list = field(default_factory=list)
    near_key: list = field(default_factory=list)
    near_hit: list = field(default_factory=list)
    near_open: list = field(default_factory=list)
    tie_pix: list = field(default_factory=list)      # robust hits near the running nearest
    tie_tri: list = field(default_factory=list)
    tie_depth: list = field(default_factory=list)


class _Tiler:
    """Tests a batch of triangles against the pixel grid of their boxes, by broadcasting."""

    def __init__(self, coef, state, width, height, row0, ox, oy, key_lo, key_hi, uncertainty,
                 widest, persp, open_edges, depth_tie):
        self.coef, self.state = coef, state
        self.uncertainty, self.widest, self.persp = uncertainty, widest, persp
        self.width, self.height, self.ox, self.oy = width, height, ox, oy
        self.row0 = row0
        self.key_lo, self.key_hi = key_lo, key_hi
        self.open_edges, self.depth_tie = open_edges, depth_tie

    def tile(self, tri, i0, j0, bw, bh, gw, gh):
        """tri (n,) global ids; boxes start at pixel (i0, j0) with bw × bh pixels; the grid is
        gw × gh (≥ the box; cells outside the box are ignored)."""
        c = self.coef[tri]
        cols = np.arange(gw)
        rows = np.arange(gh)
        x = (i0[:, None] + cols) + self.ox                    # (n, gw)
        y = (j0[:, None] + rows) + self.oy                    # (n, gh)

        def plane(k):
            return (c[:, k, None] * x)[:, None, :] + (c[:, k + 1, None] * y
                                                       + c[:, k + 2, None])[:, :, None]

        d0, d1, d2 = plane(0), plane(3), plane(6)              # (n, gh, gw) edge distances
        dmin = np.minimum(np.minimum(d0, d1), d2)
        key = plane(9)
        ok = (key >= self.key_lo) & (key <= self.key_hi)
        ok &= (cols < bw[:, None])[:, None, :]
        ok &= (rows < bh[:, None])[:, :, None]
        # the edge band: EDGE_PIXELS, or float32's uncertainty at this sample's depth if larger
        # (perspective key = −1/depth, so uncertainty/depth = −uncertainty·key)
        if self.widest[tri].max() <= EDGE_PIXELS:     # the usual case: no float32 widening
            band = EDGE_PIXELS
        else:
            unc = self.uncertainty[tri][:, None, None]
            band = np.maximum(EDGE_PIXELS, -unc * key if self.persp else unc)
        robust = ok & (dmin > band)
        near = ok & (dmin >= -band) & ~robust

        def pixels(mask):
            t, r, q = np.nonzero(mask)
            pix = (self.height - 1 - self.row0 - (j0[t] + r)) * self.width + (i0[t] + q)
            return t, pix

        t, hp = pixels(robust)
        hk = key[robust]
        st = self.state
        np.minimum.at(st.zkey, hp, hk)
        now = st.zkey[hp]
        won = hk <= now
        st.winner[hp[won]] = tri[t[won]]
        # hits within float32 depth noise of the nearest so far may tie with the final nearest
        # (which is nearer still): kept, and sorted out at the end
        d, d_now = _key_to_depth(hk, self.persp), _key_to_depth(now, self.persp)
        tie = d <= d_now + self.depth_tie
        st.tie_pix.append(hp[tie])
        st.tie_tri.append(tri[t[tie]])
        st.tie_depth.append(d[tie])
        if near.any():
            t, npx = pixels(near)
            nt = tri[t]
            bn = band if np.isscalar(band) else band[near]
            dn = (d0[near], d1[near], d2[near])
            opened = self.open_edges[nt]
            # an open edge (silhouette, boundary) of this triangle passes within the band
            op = ((dn[0] <= bn) & opened[:, 0]) | ((dn[1] <= bn) & opened[:, 1]) \
                | ((dn[2] <= bn) & opened[:, 2])
            st.near_pix.append(npx)
            st.near_tri.append(nt)
            st.near_key.append(key[near])
            st.near_hit.append(dmin[near] >= -RASTER_EPS)
            st.near_open.append(op)


def edge_uncertainty(camera, world):
    """Per-triangle float32 uncertainty of an edge's place, in pixels at depth 1 (perspective;
    divide by the sample's depth) or in pixels (orthographic).

    A renderer intersecting rays in float32 world space places a triangle's edges to within a
    few ulps of its largest coordinate (camera or vertex). Far from the origin (1e5 BU: ulp
    0.0078) that is many pixels; near it, far below ``EDGE_PIXELS``.

    world : (m, 3, 3) float64 world-space corners
    returns : (m,) float64
    """
    width, _ = transform.image_size(camera)
    xmin, xmax, _, _ = transform.viewplane(camera)
    magnitude = np.maximum(np.abs(world).max(axis=(1, 2)),
                           np.abs(camera.matrix_world[:3, 3]).max())
    uncertainty = FLOAT32_EDGE_ULPS * np.finfo(np.float32).eps * magnitude      # BU
    if camera.type == "ORTHO":
        return uncertainty * width / (xmax - xmin)
    return uncertainty * camera.clip_start * width / (xmax - xmin)


def _edge_keys(a, b, n):
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    return lo * n + hi


def open_edges(tris, coef, ok):
    """Which triangle edges are *open* on screen, (m, 3) bool (edge i joins corners i+1, i+2
    and is the zero line of edge function i).

    An edge is closed when another triangle of the same object shares it (the same two
    vertices, by index or by object-space position) and lies on the other side of it on
    screen: a watertight renderer (Cycles, EEVEE) then hits one of the two wherever the edge
    lands, so nothing behind can show through. A boundary edge, a silhouette (the neighbour
    folds back to the same side) or an edge shared only with an edge-on triangle is open.
    """
    m = len(tris)
    opened = np.ones((m, 3), dtype=bool)
    if m == 0:
        return opened
    corner = tris.corner
    a = corner[:, [1, 2, 0]].reshape(-1)
    b = corner[:, [2, 0, 1]].reshape(-1)
    n = max(len(tris.positions), 1)
    _close(_edge_keys(a, b, n), coef, ok, opened)
    left = np.flatnonzero(opened.reshape(-1))
    if len(left):
        # corners that are distinct vertices at the same place (split normals, seams) weld
        k = len(left)
        ends = np.concatenate([a[left], b[left]])
        obj = np.tile(tris.object[left // 3], 2).astype(np.float64)
        rows = np.c_[obj, tris.positions[ends] + 0.0]   # + 0.0: −0.0 and 0.0 are one place
        rows = np.ascontiguousarray(rows).view(np.dtype((np.void, 32))).reshape(-1)
        weld = np.unique(rows, return_inverse=True)[1].reshape(-1).astype(np.int64)
        sub = np.ones(k, dtype=bool)
        _close(_edge_keys(weld[:k], weld[k:], 2 * k), coef, ok, sub, rows_of=left)
        flat = opened.reshape(-1)
        flat[left] = sub
    return opened


def _close(keys, coef, ok, opened, rows_of=None):
    """Mark half-edges closed (opened[h] = False) that have a partner with the same key on the
    other side of the edge line. keys : (k,) int64 per half-edge; rows_of : (k,) global
    half-edge index (3 t + i) of each key, identity when None; opened : (k, 1) or (m, 3)."""
    h = np.arange(len(keys)) if rows_of is None else rows_of
    order = np.argsort(keys, kind="stable")
    ks = keys[order]
    same = np.flatnonzero(ks[1:] == ks[:-1])
    if not len(same):
        return
    flat = opened.reshape(-1)
    starts = np.flatnonzero(np.r_[True, ks[1:] != ks[:-1]])
    sizes = np.diff(np.r_[starts, len(ks)])

    def normal(idx):
        t, i = h[idx] // 3, h[idx] % 3
        return coef[t, 3 * i], coef[t, 3 * i + 1], ok[t]

    pairs = starts[sizes == 2]
    p, q = order[pairs], order[pairs + 1]
    ap, bp, okp = normal(p)
    aq, bq, okq = normal(q)
    closed = okp & okq & (ap * aq + bp * bq < 0)
    flat[p[closed]] = False
    flat[q[closed]] = False
    for s0, size in zip(starts[sizes > 2], sizes[sizes > 2]):     # non-manifold: rare
        g = order[s0:s0 + size]
        a, b, good = normal(g)
        dot = a[:, None] * a[None, :] + b[:, None] * b[None, :]
        other = good[:, None] & good[None, :] & (dot < 0)
        flat[g[other.any(axis=1)]] = False


def hits_at(camera, tris, tri, pixel, offset):
    """The ray through sample ``offset`` (window units inside the pixel, (0.5, 0.5) the centre;
    any value, also outside the pixel) of flat image pixels ``pixel`` (k,) on the planes of
    triangles ``tri`` (k,): returns (barycentric (k, 3), world position (k, 3)). For points
    near a sample that are not the sample itself (the float32 range of a hit)."""
    width, height = transform.image_size(camera)
    used, local = np.unique(tri, return_inverse=True)
    local = local.reshape(-1)
    C_inv = transform.camera_inverse(camera.matrix_world)
    cam = transform.transform_points(C_inv, tris.world[used].reshape(-1, 3)).reshape(-1, 3, 3)
    coef, grad, _ = _setup(camera, cam)
    b = _barycentric(_weights(coef, grad), local, pixel, width, height,
                     np.asarray(offset[0], float), np.asarray(offset[1], float))
    return b, _mix(b, tris.world[tri])


def float32_pixels(camera, tris, tri, position):
    """The float32 uncertainty of hits on triangles ``tri`` (k,) at world ``position`` (k, 3),
    in pixels: how far on screen a renderer's float32 hit may lie from the exact one
    (:func:`edge_uncertainty` at the hit's depth)."""
    unc = edge_uncertainty(camera, tris.world[tri])
    if camera.type == "ORTHO":
        return unc
    C_inv = transform.camera_inverse(camera.matrix_world)
    depth = -transform.transform_points(C_inv, position)[:, 2]
    return unc / np.maximum(depth, camera.clip_start)


def _weights(coef, grad):
    """(m, 9) coefficients of the unnormalised barycentric weights W_i = |∇w_i| · distance_i =
    a_i x + b_i y + c_i (edge i's row of ``coef`` times its gradient): b_i = W_i / Σ W."""
    out = np.zeros((len(coef), 9))
    for i in range(3):
        out[:, 3 * i:3 * i + 3] = coef[:, 3 * i:3 * i + 3] * grad[:, i, None]
    return out


def _hits(weights, world, tri, pix, width, height, ox, oy):
    """(barycentric (k, 3), world position (k, 3)) of the rays through samples ``pix`` on
    triangles ``tri``: :func:`_barycentric` then :func:`_mix`."""
    if accel.enabled():
        return accel.hits(weights, world, tri, pix, width, height, ox, oy)
    b = _barycentric(weights, tri, pix, width, height, ox, oy)
    return b, _mix(b, world[tri])


def _barycentric(weights, tri, pix, width, height, ox, oy):
    """3D barycentrics (k, 3) of the ray through sample ``pix`` (flat image index) on the plane
    of triangle ``tri`` (k,), from :func:`_weights` (one gather per sample)."""
    x = (pix % width) + ox
    y = (height - 1 - pix // width) + oy
    c = weights[tri]
    b = np.zeros((len(tri), 3))
    for i in range(3):
        b[:, i] = c[:, 3 * i] * x + c[:, 3 * i + 1] * y + c[:, 3 * i + 2]
    b /= (b[:, 0] + b[:, 1] + b[:, 2])[:, None]
    return b


def _mix(b, W):
    # written out: a sum over an axis of 3 is slow
    return b[:, 0, None] * W[:, 0] + b[:, 1, None] * W[:, 1] + b[:, 2, None] * W[:, 2]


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
    weights: np.ndarray         # (m, 9) barycentric weights (_weights)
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


#: Below this many triangles the per-triangle set-up of a view runs on one thread.
_PARALLEL_SETUP = 20_000


def _triangles_setup(camera, world, ox, oy):
    """The per-triangle part of :func:`view` for world corners (k, 3, 3): a tuple of (k, ...)
    arrays (coef, grad, ok, i0, i1, j0, j1, live, uncertainty, widest). Each triangle's rows
    depend on that triangle alone, so chunks of triangles may run on threads."""
    width, height = transform.image_size(camera)
    persp = camera.type == "PERSP"
    k = len(world)
    C_inv = transform.camera_inverse(camera.matrix_world)
    cam = transform.transform_points(C_inv, world.reshape(-1, 3)).reshape(k, 3, 3)
    coef, grad, ok = _setup(camera, cam)
    xmin, xmax, ymin, ymax, inside_slab = _bounds(camera, cam)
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
    return coef, grad, ok, i0, i1, j0, j1, live, uncertainty, widest


def view(camera, tris, offset=(0.5, 0.5), workers=1):
    """The :class:`View` of ``tris`` by ``camera`` for samples at ``offset`` in each pixel.

    workers : threads for the per-triangle set-up (numpy releases the GIL in its loops); the
        result is the same for any number
    """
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
                                                              ox, oy),
                                   zip(cuts[:-1], cuts[1:])))
        got = [np.concatenate(arrays) for arrays in zip(*chunks)]
    else:
        got = _triangles_setup(camera, tris.world, ox, oy)
    coef, grad, ok, i0, i1, j0, j1, live, uncertainty, widest = got
    ids = np.flatnonzero(live)
    if persp:      # key = −1/depth grows with depth, so the slab is a key interval
        key_lo, key_hi = -1.0 / camera.clip_start, -1.0 / camera.clip_end
    else:
        key_lo, key_hi = camera.clip_start, camera.clip_end
    # two hits closer in depth than float32 can tell apart are a tie (each placed to a few ulps)
    magnitude = max(float(np.abs(tris.world).max()) if m else 0.0,
                    float(np.abs(camera.matrix_world[:3, 3]).max()))
    depth_tie = 2 * FLOAT32_POSITION_ULPS * float(np.finfo(np.float32).eps) * magnitude
    return View(camera, tris, width, height, ox, oy, persp, coef, grad, _weights(coef, grad),
                ok, ids, i0[ids],
                i1[ids], j0[ids], j1[ids], uncertainty, widest, open_edges(tris, coef, ok),
                depth_tie, key_lo, key_hi)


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


def rasterize(camera, tris, offset=(0.5, 0.5), progress=None):
    """Rasterise a :class:`Soup` as seen by ``camera``: the whole image as one strip.

    offset : (ox, oy), where inside each pixel the sample lies (window units; (0.5, 0.5) is the
        centre, as Cycles samples with a 0.01-wide filter)
    progress : optional callable(done, total) over candidate pairs
    returns : :class:`Raster`
    """
    v = view(camera, tris, offset)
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
    v = view
    width, height = v.width, v.height
    # window rows of the strip: image row r is window row height − 1 − r
    jlo, jhi = height - r1, height - 1 - r0
    mine = (v.j1 >= jlo) & (v.j0 <= jhi)
    ids = v.ids[mine]
    i0, j0 = v.i0[mine], np.maximum(v.j0[mine], jlo)
    bw, bh = v.i1[mine] - i0 + 1, np.minimum(v.j1[mine], jhi) - j0 + 1

    npix = (r1 - r0) * width
    state = _State(zkey=np.full(npix, np.inf), winner=np.full(npix, -1, dtype=np.int64))
    tiler = _Tiler(v.coef, state, width, height, r0, v.ox, v.oy, v.key_lo, v.key_hi,
                   v.uncertainty, v.widest, v.persp, v.open_edges, v.depth_tie)

    # Group triangles by bounding-box size, rounded up to a few grid sizes, so each group is one
    # broadcast (triangles × rows × columns) with no per-candidate gathers.
    gw, gh = _grid_size(bw), _grid_size(bh)
    groups, inverse = np.unique(gw * (max(width, height) + 1) + gh, return_inverse=True)
    inverse = inverse.reshape(-1)
    order = np.argsort(inverse, kind="stable")
    bounds = np.searchsorted(inverse[order], np.arange(len(groups) + 1))
    total_cells = int(np.sum(gw * gh))
    if accel.enabled():
        # the same triangles in the same order, one compiled sweep (accel.raster_strip)
        got = accel.raster_strip(v.coef, ids[order], i0[order], j0[order], bw[order],
                                 bh[order], width, height, r0, v.ox, v.oy, v.key_lo, v.key_hi,
                                 v.uncertainty, v.widest, v.persp, v.open_edges, v.depth_tie,
                                 state.zkey, state.winner)
        for name, value in zip(("near_pix", "near_tri", "near_key", "near_hit", "near_open",
                                "tie_pix", "tie_tri", "tie_depth"), got):
            getattr(state, name).append(value)
        if progress is not None:
            progress(total_cells, total_cells)
        return _finish(state, v, r0, r1)
    done = 0
    for g in range(len(groups)):
        sel = order[bounds[g]:bounds[g + 1]]
        cw, ch = int(gw[sel[0]]), int(gh[sel[0]])
        if cw * ch <= CHUNK:
            step = max(1, CHUNK // (cw * ch))
            for a in range(0, len(sel), step):
                part = sel[a:a + step]
                tiler.tile(ids[part], i0[part], j0[part], bw[part], bh[part], cw, ch)
                done += len(part) * cw * ch
                if progress is not None:
                    progress(done, total_cells)
        else:
            # a huge triangle: sweep its box in bands of rows
            band = max(1, CHUNK // cw)
            for k in sel:
                for r in range(0, int(bh[k]), band):
                    rows = min(band, int(bh[k]) - r)
                    tiler.tile(ids[k:k + 1], i0[k:k + 1], j0[k:k + 1] + r, bw[k:k + 1],
                               np.array([rows]), cw, rows)
                done += cw * ch
                if progress is not None:
                    progress(done, total_cells)
    return _finish(state, v, r0, r1)


def _finish(state, view, r0, r1):
    """The nearest hit per pixel of rows r0 … r1 − 1, its barycentrics, and the other
    candidates (Raster)."""
    tris, persp, depth_tie = view.tris, view.persp, view.depth_tie
    width, height = view.width, view.height
    npix = (r1 - r0) * width
    zrobust, robust = state.zkey, state.winner
    zkey, winner = zrobust.copy(), robust.copy()
    extra = _no_extra()
    edge = np.zeros(npix, dtype=bool)
    cand_px, cand_tri, cand_kind = [], [], []
    if state.near_pix:
        npx, ntri = np.concatenate(state.near_pix), np.concatenate(state.near_tri)
        nk, nhit = np.concatenate(state.near_key), np.concatenate(state.near_hit)
        nopen = np.concatenate(state.near_open)
        nd = _key_to_depth(nk, persp)
        # a band pair counts where it is not hidden behind the nearest robust hit (depth ties
        # up to float32 noise count: a mesh's neighbours meet at equal depth)
        visible = nd <= _key_to_depth(zrobust[npx], persp) + depth_tie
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
        cand_px += [npx[reach], behind_px]
        cand_tri += [ntri[reach], robust[behind_px]]
        cand_kind += [np.full(int(reach.sum()), BAND, np.int8),
                      np.full(len(behind_px), BEHIND, np.int8)]
    if state.tie_pix:
        tpx, ttri = np.concatenate(state.tie_pix), np.concatenate(state.tie_tri)
        td = np.concatenate(state.tie_depth)
        tie = (ttri != winner[tpx]) & (td <= _key_to_depth(zkey[tpx], persp) + depth_tie)
        cand_px.append(tpx[tie])
        cand_tri.append(ttri[tie])
        cand_kind.append(np.full(int(tie.sum()), DEPTH, np.int8))
    if cand_px:
        cand_px, cand_tri = np.concatenate(cand_px), np.concatenate(cand_tri)
        cand_kind = np.concatenate(cand_kind)
        keep = cand_tri != winner[cand_px]
        cand_px, cand_tri, cand_kind = cand_px[keep], cand_tri[keep], cand_kind[keep]
        pair = cand_px * (len(tris) + 1) + (cand_tri + 1)
        _, first = np.unique(pair, return_index=True)
        cand_px, cand_tri, cand_kind = cand_px[first], cand_tri[first], cand_kind[first]
        bary = np.zeros((len(cand_px), 3))
        pos = np.zeros((len(cand_px), 3))
        tri_c = cand_tri >= 0
        if tri_c.any():
            bary[tri_c], pos[tri_c] = _hits(view.weights, tris.world, cand_tri[tri_c],
                                            cand_px[tri_c] + r0 * width, width, height,
                                            view.ox, view.oy)
        extra = Extra(cand_px + r0 * width, cand_tri, bary, pos, cand_kind)
        edge[cand_px] = True

    covered = np.flatnonzero(winner >= 0)
    tri = winner[covered]
    depth_img = np.full(npix, np.inf)
    bary, position = _hits(view.weights, tris.world, tri, covered + r0 * width, width, height,
                           view.ox, view.oy)
    depth_img[covered] = _key_to_depth(zkey[covered], persp)
    obj = np.full(npix, -1, dtype=np.int64)
    obj[covered] = tris.object[tri]
    shape = (r1 - r0, width)
    return Raster(triangle=winner.reshape(shape), object=obj.reshape(shape),
                  depth=depth_img.reshape(shape), edge=edge.reshape(shape),
                  hit_pixel=covered, hit_barycentric=bary, hit_position=position,
                  extra=extra)
