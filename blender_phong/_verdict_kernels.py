"""The verdict's compiled kernels (imported only when numba is, for an evaluation on its
kernels): ``judgement.judge``'s per-pixel errors, ``metrics._partial``'s counts and extremes
and the report PNGs' display bytes (``srgb.display_bytes``), each in one pass over the pixels
instead of numpy's dozens of whole-array temporaries.

Each function is the numpy code's floating-point operations in the same order, one pixel at a
time (numba does not contract a * b + c into a fused multiply-add without fastmath), so the
results are numpy's bit for bit; sums over pixels are left to numpy (:func:`tally` writes the
values numpy sums, in its order), since numpy's pairwise summation is part of the verdict's
numbers. ``tests/test_verdict_kernels.py`` checks every result against the numpy judgement.
The render may be float32 and strided (a view of the render file's band): it is read as
float64, as ``np.asarray(render, np.float64)`` makes it, without that copy.
"""

import math

import numba
import numpy as np

jit = numba.njit(cache=True, nogil=True, error_model="numpy")


@numba.njit(inline="always")
def _maximum(a, b):
    """np.maximum of two floats: a NaN wins."""
    if a != a:
        return a
    if b != b:
        return b
    return a if a >= b else b


@jit
def errors(render, reference, primary, best, squared):
    """Per pixel of render (h, w, 3) against reference (h, w, 3) float64: ``primary`` (h, w)
    the largest channel's absolute difference (NaN where the render is not finite), ``best``
    the same with inf there, ``squared`` the difference's squared length (``judgement.judge``
    before its candidates), written in place."""
    h, w = primary.shape
    for y in range(h):
        for x in range(w):
            r0 = np.float64(render[y, x, 0])
            r1 = np.float64(render[y, x, 1])
            r2 = np.float64(render[y, x, 2])
            d0 = abs(r0 - reference[y, x, 0])
            d1 = abs(r1 - reference[y, x, 1])
            d2 = abs(r2 - reference[y, x, 2])
            squared[y, x] = d0 * d0 + d1 * d1 + d2 * d2
            if math.isfinite(r0) and math.isfinite(r1) and math.isfinite(r2):
                p = _maximum(_maximum(d0, d1), d2)
                primary[y, x] = p
                best[y, x] = p
            else:
                primary[y, x] = np.nan
                best[y, x] = np.inf


@jit
def tally(best, primary, d2, coverage, edge, ties, has_ties, tol, obj_d2, bg_d2):
    """``metrics._partial``'s counts and extremes of one judged band, all (h, w): ``best``,
    ``primary``, ``d2`` (Σ over channels of (render − matched)²) float64, ``coverage``,
    ``edge``, ``ties`` bool (``ties`` read when ``has_ties``). Writes the squared errors of the
    object and background pixels in image order into ``obj_d2`` and ``bg_d2`` (inf where
    ``best`` is not finite), for numpy to sum. Returns a tuple of int64 counts and indices:
    (object pixels, background pixels, object within, background within, non-finite,
    second-candidate, candidate pixels, ties, worst object pixel's flat index, worst
    background's, first non-finite's (−1: none), 1 when a ``best`` is NaN (the caller uses
    numpy's rules, which NaN changes) else 0) and (worst object error, worst background's)."""
    h, w = best.shape
    n_obj = n_bg = within = bg_within = bad = second = n_edge = n_ties = 0
    at_obj = at_bg = first_bad = -1
    top_obj = top_bg = -1.0
    nan = 0
    for y in range(h):
        for x in range(w):
            i = y * w + x
            b = best[y, x]
            if b != b:
                nan = 1
            finite = math.isfinite(b)
            sq = d2[y, x] if finite else np.inf
            ranked = b if finite else np.inf     # metrics: where(finite, best, inf)
            if not finite:
                bad += 1
                if first_bad < 0:
                    first_bad = i
            if b <= tol and not (primary[y, x] <= tol):
                second += 1
            if edge[y, x]:
                n_edge += 1
            if coverage[y, x]:
                obj_d2[n_obj] = sq
                n_obj += 1
                if b <= tol:
                    within += 1
                if ranked > top_obj:
                    top_obj, at_obj = ranked, i
                if has_ties and ties[y, x]:
                    n_ties += 1
            else:
                bg_d2[n_bg] = sq
                n_bg += 1
                if b <= tol:
                    bg_within += 1
                if ranked > top_bg:
                    top_bg, at_bg = ranked, i
    counts = (n_obj, n_bg, within, bg_within, bad, second, n_edge, n_ties, at_obj, at_bg,
              first_bad, nan)
    return counts, (top_obj, top_bg)


@jit
def written_and_needed(render, reference, coverage, tol):
    """(np.any(render), np.any(np.abs(reference[coverage]) > tol)) of an AOV band: whether
    the render wrote anything, and whether the formula's term is above the tolerance on an
    object pixel."""
    h, w = coverage.shape
    written = needed = False
    for y in range(h):
        for x in range(w):
            for c in range(3):
                if render[y, x, c] != 0:
                    written = True
                if coverage[y, x] and abs(reference[y, x, c]) > tol:
                    needed = True
            if written and needed:
                return True, True
    return written, needed


@jit
def display_bytes(image, thresholds, out):
    """``srgb.display_bytes`` of image (h, w, c) any float into ``out`` (h, w, c) uint8: each
    value's byte is the count of ``thresholds`` (``srgb.display_thresholds``, 255 increasing
    float64s) at or below it, NaN 0."""
    h, w, c = image.shape
    for y in range(h):
        for x in range(w):
            for k in range(c):
                v = np.float64(image[y, x, k])
                lo, hi = 0, 255              # the count is in [lo, hi]
                if v != v:
                    hi = 0
                while lo < hi:
                    mid = (lo + hi) // 2     # is thresholds[mid] ≤ v: the count is > mid
                    if thresholds[mid] <= v:
                        lo = mid + 1
                    else:
                        hi = mid
                out[y, x, k] = lo
