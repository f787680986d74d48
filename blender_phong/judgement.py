"""Judging an image against the evaluation, pixel by pixel: each pixel's error to its nearest
hit's value and to its best candidate (``docs/verdict.md``: a pixel passes when the render
matches, within the tolerance, any colour a correct renderer may produce there). The counts,
sums and the verdict over an image are :mod:`metrics`'; :mod:`compare` puts them together.
"""

from __future__ import annotations

import numpy as np

from .evaluate import Candidates
from .lighting import dot


class CompareError(ValueError):
    """The render and the scene cannot be compared (size mismatch, wrong shapes)."""


class Judgement:
    """Per-pixel result of judging one image against the evaluation, all (H, W) top row first.

    primary : error to the nearest hit's own value (or the background); NaN where the render is
        not finite
    best : error to the best candidate (≤ primary; inf where the render is not finite)
    matched : (H, W, 3) the colour of that best candidate (the nearest point of its range),
        made when asked for: the verdict needs it only where a second candidate matched
    row : (H, W) int64, the candidate row that matched best, −1 for the nearest hit's own value
    """

    def __init__(self, primary, best, row, reference, fixed=None, squared=None):
        self.primary, self.best, self.row = primary, best, row
        self._reference = reference      # (H, W, 3) float64, the nearest hits' values
        self._fixed = fixed              # (flat pixels, colours (k, 3)) of the second matches
        self._squared = squared          # (H, W) Σ over channels of (render − reference)²

    @property
    def matched(self):
        matched = self._reference.reshape(-1, 3).copy()
        if self._fixed is not None:
            pixel, colour = self._fixed
            matched[pixel] = colour
        return matched.reshape(self._reference.shape)

    def squared_errors(self, render, copy=True):
        """(H, W): Σ over channels of (render − matched)², ``render`` the judged image (a new
        array, or with ``copy=False`` the judgement's own where no second candidate matched:
        the caller does not change it)."""
        if self._fixed is None or not len(self._fixed[0]):
            return self._squared.copy() if copy else self._squared
        d2 = self._squared.copy()
        pixel, colour = self._fixed
        # the matched colours of those pixels, as :attr:`matched` has them (the last
        # assignment to a pixel wins)
        at = np.unique(pixel)
        matched = self._reference.reshape(-1, 3)[at]
        matched[np.searchsorted(at, pixel)] = colour
        with np.errstate(invalid="ignore", over="ignore"):
            diff = _pixels(render, at) - matched
            d2.reshape(-1)[at] = dot(diff, diff)
        return d2

    def second(self, tol):
        """Pixels that match only a second candidate at tolerance ``tol``."""
        with np.errstate(invalid="ignore"):
            return (self.best <= tol) & ~(self.primary <= tol)


def compiled(evaluation):
    """The compiled judgement (``_verdict_kernels``) for an evaluation that ran on numba's
    kernels (numba is loaded then: judging in one pass costs nothing more), else None: the
    numpy judgement, its definition."""
    backend = getattr(evaluation, "backend", None)
    if getattr(backend, "name", "") != "numba":
        return None
    from . import _verdict_kernels
    return _verdict_kernels


def _candidate_values(cand, name):
    """(pixel, low, high) of candidate rows ``cand`` for term ``name``, or Nones."""
    if cand is None or not len(cand):
        return None, None, None
    value = np.asarray(getattr(cand, name), np.float64)
    low = getattr(cand, "low", {}).get(name, value)
    high = getattr(cand, "high", {}).get(name, value)
    return np.asarray(cand.pixel, np.int64), np.asarray(low, np.float64), \
        np.asarray(high, np.float64)


def _pixels(image, pixel):
    """(k, 3) float64: the pixels at flat indices ``pixel`` of an (H, W, 3) image, without
    converting the whole image (a float32 render, a strided view of its file's band)."""
    image = np.asarray(image)
    y, x = np.divmod(np.asarray(pixel, np.int64), image.shape[1])
    return np.asarray(image[y, x], np.float64)


def judge(render, reference, pixel=None, low=None, high=None, kernels=None):
    """Judge ``render`` (H, W, 3) against ``reference`` (H, W, 3) and the candidate rows
    (``pixel`` (k,) flat indices, each a colour range ``low`` … ``high`` (k, 3), a point when
    equal). A pixel's error to a candidate is its largest channel distance to that range.
    ``kernels``: the compiled judgement (``_verdict_kernels``, when the evaluation ran on numba):
    the same numbers, bit for bit, in one pass. Returns :class:`Judgement`."""
    reference = np.asarray(reference, dtype=np.float64)
    h, w = reference.shape[:2]
    if kernels is not None:
        render = np.asarray(render)
        primary, best = np.empty((h, w)), np.empty((h, w))
        squared = np.empty((h, w))
        kernels.errors(render, reference, primary, best, squared)
        best = best.reshape(-1)
        finite = None
    else:
        render = np.asarray(render, dtype=np.float64)
        # written out per channel: numpy's reductions over an axis of 3 are several times
        # slower
        fin = np.isfinite(render)
        finite = fin[..., 0] & fin[..., 1] & fin[..., 2]
        with np.errstate(invalid="ignore", over="ignore"):
            diff = np.abs(render - reference)
            primary = np.maximum(np.maximum(diff[..., 0], diff[..., 1]), diff[..., 2])
            squared = dot(diff, diff)       # |d|·|d| is d·d exactly
        del diff
        primary[~finite] = np.nan
        best = np.where(finite, primary, np.inf).reshape(-1)
    row = np.full(h * w, -1, dtype=np.int64)
    fixed = None
    if pixel is not None and len(pixel):
        high = low if high is None else high
        r = _pixels(render, pixel)
        with np.errstate(invalid="ignore"):
            err = np.maximum(np.maximum(low - r, r - high), 0.0).max(axis=1)
        if finite is None:
            fin = np.isfinite(r)
            at_finite = fin[:, 0] & fin[:, 1] & fin[:, 2]
        else:
            at_finite = finite.reshape(-1)[pixel]
        err = np.where(at_finite, err, np.inf)
        np.minimum.at(best, pixel, err)
        better = (err <= best[pixel]) & (err < np.where(at_finite, primary.reshape(-1)[pixel],
                                                        np.inf))
        fixed = (pixel[better], np.clip(r[better], low[better], high[better]))
        row[pixel[better]] = np.flatnonzero(better)
    return Judgement(primary, best.reshape(h, w), row.reshape(h, w), reference, fixed, squared)


def _check_shapes(render, evaluation):
    render = np.asarray(render)
    ref = np.asarray(evaluation.image)
    if render.ndim != 3 or render.shape[2] != 3:
        raise CompareError(f"the render must be an (H, W, 3) RGB image, got shape {render.shape}")
    if render.shape != ref.shape:
        raise CompareError(
            f"the render is {render.shape[1]}x{render.shape[0]} pixels but the scene renders "
            f"{ref.shape[1]}x{ref.shape[0]} (camera resolution x percentage): render and scene "
            f"files do not belong together")
    for name in ("coverage", "edge"):
        mask = np.asarray(getattr(evaluation, name))
        if mask.shape != ref.shape[:2]:
            raise CompareError(f"evaluation.{name} has shape {mask.shape}, expected "
                               f"{ref.shape[:2]}")


def _with_float32_ranges(evaluation, render, reference, tol, kernels=None):
    """(candidates, judgement or None): the evaluation's candidates, plus, at the pixels none
    of them matches, the float32 ranges of their triangles (``Evaluation.float32_ranges``):
    asked for only there, since they cost nine evaluations of the formula per pixel. The
    judgement of the combined image comes back when it is final (no range was added)."""
    cand = getattr(evaluation, "candidates", None)
    j = judge(render, reference, *_candidate_values(cand, "image"), kernels=kernels)
    ranges = getattr(evaluation, "float32_ranges", None)
    if ranges is None:
        return cand, j
    failing = np.flatnonzero((np.isfinite(j.best) & (j.best > tol)).reshape(-1))
    if not len(failing):
        return cand, j
    extra = ranges(failing)
    if extra is None or not len(extra):
        return cand, j
    return (Candidates.concat([cand, extra]) if cand is not None else extra), None
