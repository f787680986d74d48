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


def pass_strips(scene, geom, lights, offset, progress=None, workers=None, backend=None):
    """Rasterise and shade one sample offset strip by strip (:class:`_Strip`, top to bottom),
    with every candidate a correct renderer may show there (the nearest hit's tie variants,
    the band triangles, what lies behind open edges, depth ties): memory stays bounded by a
    few strips, and strips run in parallel on ``workers`` threads (default :func:`threads`).
    Yields the set-up's seconds first, then the strips."""
    workers = threads() if workers is None else workers
    t0 = time.perf_counter()
    v = raster.view(scene.camera, geom.soup, offset, workers, backend)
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
                                                         v.backend)
        if progress is not None:
            with lock:
                done[0] += 1
                progress(done[0], len(rows))
        return _Strip(r0, r1, terms, total, rast.triangle, rast.object, ties,
                      Candidates.concat(parts), counts, t1 - t0, time.perf_counter() - t1)

    yield from in_order(strip, rows, workers)


def sample_pass(scene, geom, lights, offset, progress=None, workers=None, backend=None):
    """One sample pass as whole-image arrays (:class:`_Pass`): :func:`pass_strips` put
    together (the anti-aliased evaluation's windows need the whole pass)."""
    w, h = transform.image_size(scene.camera)
    terms = lighting.Terms(*(np.zeros((h * w, 3)) for _ in range(3)))
    total = np.zeros((h * w, 3))
    triangle = np.full((h, w), -1, dtype=np.int64)
    obj = np.full((h, w), -1, dtype=np.int64)
    ties = np.zeros(h * w, dtype=bool)
    counts = {"triangles": 0, "corners": 0, "pixels": 0}
    parts, t_raster, t_shading = [], 0.0, 0.0
    stream = pass_strips(scene, geom, lights, offset, progress, workers, backend)
    t_raster = next(stream)
    for s in stream:
        a, b = s.r0 * w, s.r1 * w
        for name in ("ambient", "diffuse", "specular"):
            getattr(terms, name)[a:b] = getattr(s.terms, name)
        total[a:b], ties[a:b] = s.total, s.ties
        triangle[s.r0:s.r1], obj[s.r0:s.r1] = s.triangle, s.object
        parts.append(s.candidates)
        for k in counts:
            counts[k] += s.counts[k]
        t_raster += s.raster_seconds
        t_shading += s.shading_seconds
    return _Pass(terms, total, triangle, obj, ties, Candidates.concat(parts), counts,
                 t_raster, t_shading)


def _shade_strip(scene, geom, lights, rast, base, backend):
    """Shade one strip's raster (its pixels start at flat image index ``base``): (terms,
    total, ties) of its own pixels, (candidate parts, counts)."""
    tri_img = rast.triangle.reshape(-1)
    covered = rast.hit_pixel
    tri = tri_img[covered]
    got = shading.shade_hits(scene, geom, tri, rast.hit_barycentric, rast.hit_position, lights,
                             backend=backend)
    n = len(tri_img)
    terms = lighting.Terms(*(np.zeros((n, 3)) for _ in range(3)))
    total = np.empty((n, 3))
    ties = np.zeros(n, dtype=bool)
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

