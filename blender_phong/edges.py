"""A triangle's edges as a watertight float32 renderer sees them: open or closed, and how
uncertain their place on screen is.

An edge shared with a neighbour on its other side is closed (nothing behind shows through it);
a boundary, a silhouette or an edge shared only with an edge-on triangle is open
(:func:`open_edges`). Far from the origin a float32 renderer places an edge, and a hit, to
within a few ulps of the largest coordinate: :func:`edge_uncertainty`, :func:`float32_pixels`
(docs/verdict.md).
"""

from __future__ import annotations

import numpy as np

from . import transform
from .tolerances import FLOAT32_EDGE_ULPS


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

