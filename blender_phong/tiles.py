"""The numpy sweep of a strip of rows: every triangle tested against the pixel grid of its
screen box, by broadcasting (the definition; ``backend.NumbaBackend`` runs the compiled sweep).

Triangles are grouped by box size, rounded up to a few grid sizes, so each group is one
broadcast (triangles × rows × columns) with no per-candidate gathers; work is chunked over
candidate (pixel, triangle) pairs, so memory stays bounded whatever the triangle sizes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .edge_functions import key_to_depth
from .tolerances import EDGE_PIXELS, RASTER_EPS

#: Grid cells (pixel × triangle candidates) tested per batch: ~ 100 bytes of temporaries each,
#: so ~ 50 MB per batch, large enough that numpy's per-call overhead is negligible.
CHUNK = 1 << 19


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
class State:
    """What the tiles accumulate: the nearest *robust* hit per pixel (the sample lies inside
    the triangle by more than its edge band) and every (pixel, triangle) pair within the band."""

    zkey: np.ndarray
    winner: np.ndarray
    near_pix: list = field(default_factory=list)
    near_tri: list = field(default_factory=list)
    near_key: list = field(default_factory=list)
    near_hit: list = field(default_factory=list)
    near_open: list = field(default_factory=list)
    # robust hits near the running nearest (the compiled sweep: near the final one, each
    # pixel's robust winner left out; raster._depth_ties adds it where it is needed)
    tie_pix: list = field(default_factory=list)
    tie_tri: list = field(default_factory=list)
    tie_depth: list = field(default_factory=list)



class Tiler:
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
        d, d_now = key_to_depth(hk, self.persp), key_to_depth(now, self.persp)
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


@dataclass
class Boxes:
    """The live triangles of one strip of rows and their pixel boxes (window columns and rows,
    clipped to the strip), grouped by grid size for the sweep.

    ids : (n,) global triangle ids; i0, j0 : (n,) the boxes' first column and row; bw, bh :
    (n,) their sizes; gw, gh : (n,) the grid sizes they are rounded up to; order : (n,) the
    triangles group by group (stable); bounds : (groups + 1,) each group's slice of ``order``
    """

    ids: np.ndarray
    i0: np.ndarray
    j0: np.ndarray
    bw: np.ndarray
    bh: np.ndarray
    gw: np.ndarray
    gh: np.ndarray
    order: np.ndarray
    bounds: np.ndarray

    @property
    def cells(self):
        """Grid cells of the whole sweep (the progress's total)."""
        return int(np.sum(self.gw * self.gh))


def boxes(view, r0, r1):
    """:class:`Boxes` of the triangles of ``view`` (a ``raster.View``) that reach image rows
    r0 … r1 − 1 (top row first)."""
    width, height = view.width, view.height
    # window rows of the strip: image row r is window row height − 1 − r
    jlo, jhi = height - r1, height - 1 - r0
    mine = (view.j1 >= jlo) & (view.j0 <= jhi)
    ids = view.ids[mine]
    i0, j0 = view.i0[mine], np.maximum(view.j0[mine], jlo)
    bw, bh = view.i1[mine] - i0 + 1, np.minimum(view.j1[mine], jhi) - j0 + 1
    # Group triangles by bounding-box size, rounded up to a few grid sizes, so each group is one
    # broadcast (triangles × rows × columns) with no per-candidate gathers.
    gw, gh = _grid_size(bw), _grid_size(bh)
    groups, inverse = np.unique(gw * (max(width, height) + 1) + gh, return_inverse=True)
    inverse = inverse.reshape(-1)
    order = np.argsort(inverse, kind="stable")
    bounds = np.searchsorted(inverse[order], np.arange(len(groups) + 1))
    return Boxes(ids, i0, j0, bw, bh, gw, gh, order, bounds)


def sweep(view, box, state, r0, progress=None):
    """Test every triangle of ``box`` (:class:`Boxes`) against its pixels, group by group, into
    ``state`` (:class:`State`, in place); ``progress(done, total)`` over grid cells."""
    tiler = Tiler(view.coef, state, view.width, view.height, r0, view.ox, view.oy, view.key_lo,
                  view.key_hi, view.uncertainty, view.widest, view.persp, view.open_edges,
                  view.depth_tie)
    ids, i0, j0, bw, bh = box.ids, box.i0, box.j0, box.bw, box.bh
    total_cells = box.cells
    done = 0
    for g in range(len(box.bounds) - 1):
        sel = box.order[box.bounds[g]:box.bounds[g + 1]]
        cw, ch = int(box.gw[sel[0]]), int(box.gh[sel[0]])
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
