"""One sample pass of an evaluation: every pixel sampled at one offset, strip by strip (rows
of ``raster.STRIP_PIXELS`` pixels, on threads), rasterised and shaded on the evaluation's
backend, with every candidate a correct renderer may show at each pixel.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from . import lighting, raster, shading, transform
from .raster import threads
from .results import BEHIND, TIE, Candidates, candidate_rows


@dataclass
class _Pass:
    """One sample pass (every pixel sampled at one offset), flat (H·W, ...) arrays."""

    terms: lighting.Terms          # (H·W, 3) each, zero where nothing is hit
    total: np.ndarray              # (H·W, 3), background where nothing is hit
    triangle: np.ndarray           # (H, W) int64, −1 for none
    object: np.ndarray             # (H, W) int64, −1 for none
    ties: np.ndarray               # (H·W,) bool, the nearest hit is a terminator tie
    candidates: Candidates
    counts: dict
    raster_seconds: float          # summed over strips (threads overlap them)
    shading_seconds: float

    @property
    def coverage(self):
        return self.triangle >= 0


@dataclass
class Frame:
    """Whole-image arrays the strips of a pass write their rows into, so the image is not
    put together again afterwards: flat (H·W, 3) terms (zero) and total, (H, W) ids, (H·W,)
    ties (see :func:`frame`)."""

    terms: lighting.Terms
    total: np.ndarray
    triangle: np.ndarray
    object: np.ndarray
    ties: np.ndarray


def frame(width, height):
    """An empty :class:`Frame` of ``width`` × ``height`` pixels (terms zero, ids −1)."""
    n = width * height
    return Frame(lighting.Terms(*(np.zeros((n, 3)) for _ in range(3))), np.zeros((n, 3)),
                 np.full((height, width), -1, dtype=np.int64),
                 np.full((height, width), -1, dtype=np.int64), np.zeros(n, dtype=bool))


@dataclass
class _Strip:
    """One strip of one sample pass: image rows r0 … r1 − 1, flat (n, ...) arrays of its own
    pixels; its candidates' ``pixel`` are flat indices of the whole image."""

    r0: int
    r1: int
    terms: lighting.Terms          # (n, 3) each, zero where nothing is hit
    total: np.ndarray              # (n, 3), background where nothing is hit
    triangle: np.ndarray           # (r1 − r0, W) int64, −1 for none
    object: np.ndarray             # (r1 − r0, W) int64, −1 for none
    ties: np.ndarray               # (n,) bool, the nearest hit is a terminator tie
    candidates: Candidates
    counts: dict
    raster_seconds: float
    shading_seconds: float


def in_order(work, items, workers):
    """``work(*item)`` for every item, yielded in order, on ``workers`` threads with at most
    ``workers`` results waiting: memory holds a few strips, never the image."""
    if workers <= 1 or len(items) <= 1:
        for item in items:
            yield work(*item)
        return
    with ThreadPoolExecutor(max_workers=min(workers, len(items))) as pool:
        pending = deque(pool.submit(work, *item) for item in items[:workers])
        queued = iter(items[workers:])
        while pending:
            result = pending.popleft().result()
            item = next(queued, None)
            if item is not None:
                pending.append(pool.submit(work, *item))
            yield result


def pass_strips(scene, geom, lights, offset, progress=None, workers=None, backend=None,
                out=None, view=None):
    """Rasterise and shade one sample offset strip by strip (:class:`_Strip`, top to bottom),
    with every candidate a correct renderer may show there (the nearest hit's tie variants,
    the band triangles, what lies behind open edges, depth ties): memory stays bounded by a
    few strips, and strips run in parallel on ``workers`` threads (default :func:`threads`).
    Yields the set-up's seconds first, then the strips.

    out : optional :class:`Frame` of the whole image: each strip writes its rows into it (on
        its own thread) and its arrays are views of those rows
    view : the ``raster.view`` of ``geom.soup`` at ``offset`` on ``backend``, when made
        already (:func:`set_up`; its seconds are then not counted here)"""
    workers = threads() if workers is None else workers
    t0 = time.perf_counter()
    v = raster.view(scene.camera, geom.soup, offset, workers, backend) if view is None else view
    yield time.perf_counter() - t0
    w = v.width
    rows = raster.strips(v)
    lock = threading.Lock()
    done = [0]

    def strip(r0, r1):
        t0 = time.perf_counter()
        rast = raster.rasterize_rows(v, r0, r1)
        t1 = time.perf_counter()
        terms, total, ties, parts, counts = _shade_strip(scene, geom, lights, rast, r0 * w,
                                                         v.backend, out)
        triangle, obj = rast.triangle, rast.object
        if out is not None:
            out.triangle[r0:r1], out.object[r0:r1] = triangle, obj
            triangle, obj = out.triangle[r0:r1], out.object[r0:r1]
        if progress is not None:
            with lock:
                done[0] += 1
                progress(done[0], len(rows))
        return _Strip(r0, r1, terms, total, triangle, obj, ties,
                      Candidates.concat(parts), counts, t1 - t0, time.perf_counter() - t1)

    yield from in_order(strip, rows, workers)


def set_up(scene, offset, workers=None, backend=None):
    """The per-scene and per-triangle set-up of a pass, (``shading.prepare``'s Geometry, the
    ``raster.view`` at ``offset``): the shading's normals on a thread of their own while the
    view's set-up runs on ``workers`` threads (each needs only the soup)."""
    workers = threads() if workers is None else workers
    soup = raster.soup(scene.objects)
    if workers <= 1:
        return shading.prepare(scene, soup=soup), raster.view(scene.camera, soup, offset, 1,
                                                              backend)
    with ThreadPoolExecutor(max_workers=1) as pool:
        normals = pool.submit(shading.prepare, scene, soup=soup)
        view = raster.view(scene.camera, soup, offset, workers, backend)
        return normals.result(), view


def sample_pass(scene, geom, lights, offset, progress=None, workers=None, backend=None):
    """One sample pass as whole-image arrays (:class:`_Pass`): :func:`pass_strips` into one
    :class:`Frame` (the anti-aliased evaluation's windows need the whole pass)."""
    w, h = transform.image_size(scene.camera)
    out = frame(w, h)
    counts = {"triangles": 0, "corners": 0, "pixels": 0}
    parts, t_raster, t_shading = [], 0.0, 0.0
    stream = pass_strips(scene, geom, lights, offset, progress, workers, backend, out)
    t_raster = next(stream)
    for s in stream:
        parts.append(s.candidates)
        for k in counts:
            counts[k] += s.counts[k]
        t_raster += s.raster_seconds
        t_shading += s.shading_seconds
    return _Pass(out.terms, out.total, out.triangle, out.object, out.ties,
                 Candidates.concat(parts), counts, t_raster, t_shading)


def _shade_strip(scene, geom, lights, rast, base, backend, out=None):
    """Shade one strip's raster (its pixels start at flat image index ``base``): (terms,
    total, ties) of its own pixels (views of ``out``'s rows, a :class:`Frame`, when given),
    (candidate parts, counts)."""
    tri_img = rast.triangle.reshape(-1)
    covered = rast.hit_pixel
    tri = tri_img[covered]
    got = shading.shade_hits(scene, geom, tri, rast.hit_barycentric, rast.hit_position, lights,
                             backend=backend)
    n = len(tri_img)
    if out is None:
        terms = lighting.Terms(*(np.zeros((n, 3)) for _ in range(3)))
        total, ties = np.empty((n, 3)), np.zeros(n, dtype=bool)
    else:
        rows = slice(base, base + n)
        t = out.terms
        terms = lighting.Terms(t.ambient[rows], t.diffuse[rows], t.specular[rows])
        total, ties = out.total[rows], out.ties[rows]
    total[:] = scene.render.background
    backend.scatter(covered, got.terms, terms, total)
    ties[covered] = got.ties
    at = covered + base
    parts = [candidate_rows(at[got.variant_of], got.variants, tri[got.variant_of], TIE)]
    extra = rast.extra
    hit = np.flatnonzero(extra.triangle >= 0)
    if len(hit):
        other = shading.shade_hits(scene, geom, extra.triangle[hit], extra.barycentric[hit],
                                   extra.position[hit], lights, backend=backend)
        parts.append(candidate_rows(extra.pixel[hit], other.terms, extra.triangle[hit],
                                    extra.kind[hit]))
        v = other.variant_of
        parts.append(candidate_rows(extra.pixel[hit][v], other.variants,
                                    extra.triangle[hit][v], TIE))
    miss = np.flatnonzero(extra.triangle < 0)
    if len(miss):
        zero = np.zeros((len(miss), 3))
        parts.append(Candidates(extra.pixel[miss], np.broadcast_to(
            scene.render.background, (len(miss), 3)).copy(), zero, zero.copy(), zero.copy(),
            np.full(len(miss), -1, np.int64), np.full(len(miss), BEHIND, np.int8)))
    return terms, total, ties, parts, got.counts

