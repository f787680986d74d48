"""Anti-aliased evaluation: N > 1 samples per pixel (N a square, s = √N) on the regular s × s
grid at offsets ((k + 0.5)/s, (l + 0.5)/s) from the pixel's bottom-left corner, one full-image
pass per offset (``passes``); the image is their mean (a box filter). Cycles' and EEVEE's sample
positions and pixel filters differ, so each pixel's one candidate is its filter envelope (see
:func:`supersampled`; docs/verdict.md).
"""

from __future__ import annotations

import copy
import math
import time

import numpy as np

from . import transform
from .camera_windows import expanded_camera
from .passes import sample_pass
from .results import ENVELOPE, TERM_NAMES, Candidates, Evaluation

#: Half-width (pixels) of the square that holds every sample a renderer's pixel filter can
#: give a pixel when it anti-aliases (the add-on's study settings: a 1.5 px filter on both
#: engines, render_settings.AA_FILTER_WIDTH): Cycles importance-samples its Gaussian over
#: ±1.5 × width (its film.cpp triples a Gaussian's width and halves it), EEVEE weights the
#: samples within filter_size of the centre, the evaluator's own box filter its pixel.
AA_FOOTPRINT = {"cycles": 2.25, "eevee": 1.5, "evaluator": 0.5}


def sample_offsets(aa_samples):
    """The s × s grid of sample offsets inside a pixel, s = √aa_samples, as (ox, oy) pairs.
    The sample whose ids are reported comes first: the centre for odd s, the one just up and
    right of it for even s."""
    s = math.isqrt(aa_samples)
    grid = [((k + 0.5) / s, (l + 0.5) / s) for l in range(s) for k in range(s)]
    first = (s // 2) * s + s // 2
    return [grid[first]] + grid[:first] + grid[first + 1:]


def supersampled(scene, geom, lights, timings, t_start, progress, backend):
    """``evaluate`` with N > 1 samples per pixel: the grid mean and the filter envelope (an
    :class:`Evaluation` of the whole image; ``timings`` continued from the set-up)."""
    w, h = transform.image_size(scene.camera)
    reach = AA_FOOTPRINT.get(scene.render.engine, 0.5)
    margin = math.ceil(reach + 0.5)
    wide = copy.copy(scene)
    wide.camera = expanded_camera(scene.camera, margin)
    W, H = w + 2 * margin, h + 2 * margin
    offsets = sample_offsets(scene.render.aa_samples)
    passes, step = len(offsets), 1.0 / math.isqrt(scene.render.aa_samples)
    inner = (slice(margin, margin + h), slice(margin, margin + w))
    sums = {name: np.zeros((h, w, 3)) for name in TERM_NAMES}
    low = {name: np.full((h, w, 3), np.inf) for name in TERM_NAMES}
    high = {name: np.full((h, w, 3), -np.inf) for name in TERM_NAMES}
    hits = np.zeros((h, w), dtype=np.int64)
    ambiguous = np.zeros((h, w), dtype=bool)
    edge = np.zeros((h, w), dtype=bool)
    counts = {"triangles": 0, "corners": 0, "pixels": 0, "candidates": 0}
    triangle = obj = None
    for p, offset in enumerate(offsets):
        def strip_progress(done, total, p=p):
            if progress is not None and total:
                progress(p * 100 + int(90 * done / total), passes * 100)

        t0 = time.perf_counter()
        one = sample_pass(wide, geom, lights, offset, strip_progress, backend=backend)
        timings["raster"] += one.raster_seconds
        for k, v in one.counts.items():
            counts[k] += v
        _add_pass(one, offset, reach, step, margin, (h, w), sums, low, high)
        cand = one.candidates
        cov = one.coverage[inner]
        hits += cov
        ambiguous |= one.ties.reshape(H, W)[inner]
        has = np.zeros(H * W, dtype=bool)
        has[cand.pixel] = True
        edge |= has.reshape(H, W)[inner]
        if triangle is None:
            triangle, obj = one.triangle[inner].copy(), one.object[inner].copy()
        else:
            edge |= one.object[inner] != obj
        timings["shading"] += time.perf_counter() - t0 - one.raster_seconds
        if progress is not None:
            progress((p + 1) * 100, passes * 100)
    mean = {name: sums[name] / passes for name in TERM_NAMES}
    edge |= (hits > 0) & (hits < passes)
    pixel = np.arange(h * w)
    envelope = Candidates(pixel, *(mean[name].reshape(-1, 3) for name in TERM_NAMES),
                          triangle.reshape(-1).copy(), np.full(h * w, ENVELOPE, np.int8),
                          low={k: v.reshape(-1, 3) for k, v in low.items()},
                          high={k: v.reshape(-1, 3) for k, v in high.items()})
    counts["candidates"] = len(envelope)
    timings["total"] = time.perf_counter() - t_start
    return Evaluation(image=mean["image"], ambient=mean["ambient"], diffuse=mean["diffuse"],
                      specular=mean["specular"], coverage=hits > 0, edge=edge,
                      triangle=triangle, object=obj, ambiguous=ambiguous, candidates=envelope,
                      object_names=tuple(ob.name for ob in scene.objects),
                      offsets=geom.soup.offsets, timings=timings, evaluations=counts,
                      backend=backend)


def _add_pass(one, offset, reach, step, margin, size, sums, low, high):
    """Add one sample pass (``passes._Pass`` of the image expanded by ``margin``) into the
    per-term ``sums`` and the envelopes ``low`` / ``high`` of the inner (h, w) = ``size``
    pixels (in place): every candidate of every sample within ``reach`` of a pixel's centre,
    widened by half a grid ``step`` of the local gradient."""
    h, w = size
    H, W = h + 2 * margin, w + 2 * margin
    inner = (slice(margin, margin + h), slice(margin, margin + w))
    values = {"image": one.total, "ambient": one.terms.ambient,
              "diffuse": one.terms.diffuse, "specular": one.terms.specular}
    cand = one.candidates
    for name in TERM_NAMES:
        value = values[name]
        sums[name] += value.reshape(H, W, 3)[inner]
        lo, hi = value.copy(), value.copy()
        if len(cand):
            c_lo, c_hi = cand.bounds(name)
            np.minimum.at(lo, cand.pixel, c_lo)
            np.maximum.at(hi, cand.pixel, c_hi)
        # between grid samples a colour moves by up to half a step of its gradient
        slack = _half_step(value.reshape(H, W, 3), step)
        lo = lo.reshape(H, W, 3) - slack
        hi = hi.reshape(H, W, 3) + slack
        (x0, x1), (y0, y1) = (_reach(offset[0], reach), _reach(offset[1], reach))
        low[name] = np.minimum(low[name], _window(lo, np.minimum, x0, x1, y0, y1, margin,
                                                  h, w))
        high[name] = np.maximum(high[name], _window(hi, np.maximum, x0, x1, y0, y1,
                                                    margin, h, w))


def _reach(o, reach):
    """Integer pixel offsets d such that the sample at offset o of pixel i + d lies within
    ``reach`` of pixel i's centre: |d + o − 0.5| ≤ reach."""
    return math.ceil(0.5 - o - reach - 1e-12), math.floor(0.5 - o + reach + 1e-12)


def _window(arr, op, x0, x1, y0, y1, margin, h, w):
    """op (np.minimum / np.maximum) over arr[row − dy, col + dx] for dx in x0..x1, dy in y0..y1
    (window y runs up, image rows down), for every inner pixel: (h, w, 3). arr is the expanded
    (h + 2 margin, w + 2 margin, 3) image."""
    cols = None
    for dx in range(x0, x1 + 1):
        part = arr[:, margin + dx:margin + dx + w]
        cols = part if cols is None else op(cols, part)
    out = None
    for dy in range(y0, y1 + 1):
        part = cols[margin - dy:margin - dy + h]
        out = part if out is None else op(out, part)
    return out


def _half_step(value, step):
    """(H, W, 3): half a grid step (``step`` pixels) of the colour's largest one-pixel change
    towards each axis neighbour, summed over the two axes: how far the colour can move between
    grid samples when it is smooth there."""
    gx = np.zeros_like(value)
    gy = np.zeros_like(value)
    dx = np.abs(np.diff(value, axis=1))
    dy = np.abs(np.diff(value, axis=0))
    gx[:, 1:] = dx
    gx[:, :-1] = np.maximum(gx[:, :-1], dx)
    gy[1:] = dy
    gy[:-1] = np.maximum(gy[:-1], dy)
    return 0.5 * step * (gx + gy)
