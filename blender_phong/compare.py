"""Compare a render with the evaluator: every pixel judged against its candidates, an error
heat-map, a report.

The rule (``docs/verdict.md``): a pixel passes when the render matches, within the tolerance,
**any** colour a correct renderer may produce there: the evaluator's value for the nearest hit
(or the background), or one of the pixel's other candidates (``Evaluation.candidates``: the
triangles whose edge band holds the pixel centre, what lies behind an open edge within that
band, the lit/unlit variant at a float32 terminator tie). A render passes when

1. no pixel is NaN or inf (rule ``nonfinite``),
2. every object pixel is within the tolerance of one of its candidates (``beyond_tolerance``),
3. every background pixel likewise (``background``: the render shows something where the
   scene has nothing).

No pixel is excused and there is no share threshold. The error of a pixel is the largest
absolute channel difference (linear RGB) to its best candidate; pixels whose best match is not
the nearest hit's own value are counted as *second-candidate* pixels.
"""

from __future__ import annotations

import json
import math
import os
import queue
import tempfile
import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .evaluate import KIND_NAMES, Candidates
from .imageio import AOV_NAMES
from .lighting import dot
from .tolerances import CYCLES_MAX_ABS, EEVEE_MAX_ABS

#: PSNR peak: 1.0, the display white of a linear image (values may exceed it; PSNR is a summary).
PSNR_PEAK = 1.0

#: Machine ids of the pass rules, in the order they are checked (``Metrics.rule``).
RULES = ("nonfinite", "beyond_tolerance", "background")


class CompareError(ValueError):
    """The render and the scene cannot be compared (size mismatch, wrong shapes)."""


def default_tolerance(engine):
    """The max abs error a study render from ``engine`` is allowed (tolerances.py): the one
    place the per-engine tolerance is chosen."""
    return EEVEE_MAX_ABS if str(engine).lower() == "eevee" else CYCLES_MAX_ABS


# ---------------------------------------------------------------------------------------------
# judging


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

    def squared_errors(self, render):
        """(H, W): Σ over channels of (render − matched)², ``render`` the judged image."""
        d2 = self._squared.copy()
        if self._fixed is not None and len(self._fixed[0]):
            pixel, colour = self._fixed
            # the matched colours of those pixels, as :attr:`matched` has them (the last
            # assignment to a pixel wins)
            at = np.unique(pixel)
            matched = self._reference.reshape(-1, 3)[at]
            matched[np.searchsorted(at, pixel)] = colour
            with np.errstate(invalid="ignore", over="ignore"):
                diff = np.asarray(render, np.float64).reshape(-1, 3)[at] - matched
                d2.reshape(-1)[at] = dot(diff, diff)
        return d2

    def second(self, tol):
        """Pixels that match only a second candidate at tolerance ``tol``."""
        with np.errstate(invalid="ignore"):
            return (self.best <= tol) & ~(self.primary <= tol)


def _candidate_values(cand, name):
    """(pixel, low, high) of candidate rows ``cand`` for term ``name``, or Nones."""
    if cand is None or not len(cand):
        return None, None, None
    value = np.asarray(getattr(cand, name), np.float64)
    low = getattr(cand, "low", {}).get(name, value)
    high = getattr(cand, "high", {}).get(name, value)
    return np.asarray(cand.pixel, np.int64), np.asarray(low, np.float64), \
        np.asarray(high, np.float64)


def judge(render, reference, pixel=None, low=None, high=None):
    """Judge ``render`` (H, W, 3) against ``reference`` (H, W, 3) and the candidate rows
    (``pixel`` (k,) flat indices, each a colour range ``low`` … ``high`` (k, 3), a point when
    equal). A pixel's error to a candidate is its largest channel distance to that range.
    Returns :class:`Judgement`."""
    render = np.asarray(render, dtype=np.float64)
    reference = np.asarray(reference, dtype=np.float64)
    h, w = reference.shape[:2]
    # written out per channel: numpy's reductions over an axis of 3 are several times slower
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
        flat = render.reshape(-1, 3)
        r = flat[pixel]
        with np.errstate(invalid="ignore"):
            err = np.maximum(np.maximum(low - r, r - high), 0.0).max(axis=1)
        err = np.where(finite.reshape(-1)[pixel], err, np.inf)
        np.minimum.at(best, pixel, err)
        better = (err <= best[pixel]) & (err < np.where(finite.reshape(-1)[pixel],
                                                        primary.reshape(-1)[pixel], np.inf))
        fixed = (pixel[better], np.clip(r[better], low[better], high[better]))
        row[pixel[better]] = np.flatnonzero(better)
    return Judgement(primary, best.reshape(h, w), row.reshape(h, w), reference, fixed, squared)


@dataclass
class Metrics:
    """Agreement of one image (the combined render or one AOV) with the evaluator.

    Errors are max-over-channels absolute differences in linear RGB, each pixel's to its best
    candidate. ``max_abs``, ``rmse`` (over pixels × channels) and ``psnr`` (dB, peak
    ``PSNR_PEAK``; inf when identical) are over the object pixels; the ``background_*`` ones
    over the background pixels. Positions are (x, y), x right, y down from the top-left.
    """

    width: int
    height: int
    tol: float
    object_pixels: int            # covered pixels: every one is judged
    background_pixels: int        # not covered: every one is judged
    candidate_pixels: int         # pixels with more than one candidate (edges, ties)
    max_abs: float
    rmse: float
    psnr: float
    within: int                   # object pixels within tol of a candidate
    background_max_abs: float
    background_rmse: float
    background_within: int
    nonfinite: int                # render pixels (whole image) with a NaN or inf channel
    second_candidate_pixels: int = 0
    second_by_kind: dict = field(default_factory=dict)   # what they matched: kind → pixels
    worst: tuple | None = None    # the worst object pixel
    worst_triangle: tuple | None = None   # (object name, triangle index in it) at ``worst``
    background_worst: tuple | None = None
    first_nonfinite: tuple | None = None
    first_nonfinite_triangle: tuple | None = None
    tie_pixels: int = 0           # object pixels at a float32 terminator tie
    aovs: dict = field(default_factory=dict)  # AOV name → Metrics
    #: AOVs the render has but left black where the formula's term is not: not written (Cycles
    #: runs no shader AOV from OSL), so not judged
    unwritten_aovs: list = field(default_factory=list)
    _object_errors: np.ndarray = field(default=None, repr=False, compare=False)
    _background_errors: np.ndarray = field(default=None, repr=False, compare=False)
    _second: tuple = field(default=None, repr=False, compare=False)
    _judgement: Judgement = field(default=None, repr=False, compare=False)

    @property
    def compared_pixels(self):
        """The judged object pixels: all of them (kept for readers of older reports)."""
        return self.object_pixels

    @property
    def share_within(self):
        """Share of the object pixels within ``tol`` of a candidate (1.0 when there are
        none)."""
        return self.within / self.object_pixels if self.object_pixels else 1.0

    @property
    def background_share_within(self):
        return self.background_within / self.background_pixels if self.background_pixels else 1.0

    def counts(self, tol=None):
        """(object pixels beyond tol, background pixels beyond tol, second-candidate pixels),
        recounted from the stored errors for a tolerance other than the metrics' own."""
        tol = self.tol if tol is None else tol
        if tol != self.tol and self._object_errors is None:
            # judged band by band (compare_bands): the per-pixel errors were not kept
            raise ValueError(f"these metrics were judged at {self.tol:g} band by band: judge "
                             f"again to count at {tol:g}")
        if tol == self.tol:
            return (self.object_pixels - self.within,
                    self.background_pixels - self.background_within,
                    self.second_candidate_pixels)
        obj = self.object_pixels - _count_within(self._object_errors, tol)
        bg = self.background_pixels - _count_within(self._background_errors, tol)
        primary, best = self._second
        with np.errstate(invalid="ignore"):
            second = int(((best <= tol) & ~(primary <= tol)).sum())
        return obj, bg, second

    def shares(self, tol):
        """(object share, background share) within ``tol``."""
        obj, bg, _ = self.counts(tol)
        return (1.0 - obj / self.object_pixels if self.object_pixels else 1.0,
                1.0 - bg / self.background_pixels if self.background_pixels else 1.0)

    def rule(self, tol=None):
        """The machine id of the first rule the render breaks (``RULES``), or None."""
        obj, bg, _ = self.counts(tol)
        if self.nonfinite:
            return "nonfinite"
        if obj:
            return "beyond_tolerance"
        if bg:
            return "background"
        return None

    def passed(self, tol=None):
        """True when no pixel is NaN/inf and *every* pixel, object and background, is within
        ``tol`` (default: the metrics' own) of one of its candidates. No share threshold: we
        know every colour a correct renderer may produce, so nothing is excused."""
        return self.rule(tol) is None

    def summary(self, tol=None):
        """The one-line verdict: PASS with counts, or FAIL naming each broken rule and where."""
        tol = self.tol if tol is None else tol
        obj, bg, second = self.counts(tol)
        t = _sci(tol)
        if self.rule(tol) is None:
            if not second:
                tail = "no pixel needed a second candidate"
            elif tol == self.tol and self.second_by_kind:
                kinds = ", ".join(f"{n} {k}" for k, n in self.second_by_kind.items())
                tail = f"{second} matched a second candidate ({kinds})"
            else:
                tail = f"{second} matched a second candidate"
            return (f"PASS: {self.object_pixels} object and {self.background_pixels} background "
                    f"pixels within {t} (max abs {_sci(self.max_abs)}); {tail}")
        reasons = []
        if self.nonfinite:
            where = _where(self.first_nonfinite, self.first_nonfinite_triangle)
            reasons.append(f"{self.nonfinite} pixel{'s' * (self.nonfinite != 1)} NaN or inf "
                           f"(first {where})")
        if obj:
            worst = self.max_abs
            reasons.append(f"{obj} pixel{'s' * (obj != 1)} beyond {t} (worst {_sci(worst)} "
                           f"{_where(self.worst, self.worst_triangle)})")
        if bg:
            worst = self.background_max_abs
            reasons.append(f"{bg} background pixel{'s' * (bg != 1)} beyond {t} (worst "
                           f"{_sci(worst)} {_where(self.background_worst, None)}, where the "
                           f"scene has no object)")
        return "FAIL: " + "; ".join(reasons)

    def aov_lines(self):
        """The verdict's AOV lines (diagnostics: they never decide PASS or FAIL), one per judged
        AOV and one for those the render did not write."""
        lines = [f"AOV {name}: {m.summary()}" for name, m in self.aovs.items()]
        if self.unwritten_aovs:
            names = "/".join(self.unwritten_aovs)
            lines.append(f"AOV {names}: black in the render where the formula's term is not, "
                         "so not written (Cycles writes no shader AOVs from OSL): not judged")
        return lines

    def to_dict(self):
        """JSON-ready dict (inf PSNR as null: JSON has no infinity)."""
        d = {
            "passed": self.passed(), "summary": self.summary(), "rule": self.rule(),
            "second_candidate_pixels": self.second_candidate_pixels,
            "second_by_kind": dict(self.second_by_kind),
            "width": self.width, "height": self.height, "tolerance": self.tol,
            "object_pixels": self.object_pixels, "compared_pixels": self.compared_pixels,
            "background_pixels": self.background_pixels,
            "candidate_pixels": self.candidate_pixels, "tie_pixels": self.tie_pixels,
            "max_abs": self.max_abs, "rmse": self.rmse, "psnr": _finite_or_none(self.psnr),
            "within": self.within, "share_within": self.share_within,
            "background_max_abs": self.background_max_abs,
            "background_rmse": self.background_rmse,
            "background_within": self.background_within,
            "background_share_within": self.background_share_within,
            "nonfinite": self.nonfinite,
            "worst": _xy(self.worst), "worst_triangle": _tri(self.worst_triangle),
            "background_worst": _xy(self.background_worst),
            "first_nonfinite": _xy(self.first_nonfinite),
        }
        if self.aovs:
            d["aovs"] = {k: v.to_dict() for k, v in self.aovs.items()}
        if self.unwritten_aovs:
            d["aovs_not_written"] = list(self.unwritten_aovs)
        return d


def _xy(p):
    return None if p is None else {"x": p[0], "y": p[1]}


def _tri(t):
    return None if t is None else {"object": t[0], "triangle": t[1]}


def _where(xy, tri):
    if xy is None:
        return "nowhere"
    text = f"at x={xy[0]} y={xy[1]}"
    if tri is not None:
        text += f", triangle {tri[1]} of {tri[0]!r}"
    return text


def _sci(x):
    """Short number: 1e-4, 3.1e-3, 0.25, 12."""
    x = float(x)
    if x == 0 or not math.isfinite(x):
        return f"{x:g}"
    if 1e-2 <= abs(x) < 1e4:
        return f"{x:.3g}"
    mant, exp = f"{x:.2e}".split("e")
    mant = mant.rstrip("0").rstrip(".")
    return f"{mant}e{int(exp)}"


def _finite_or_none(x):
    return x if math.isfinite(x) else None


def _count_within(errors, tol):
    return int(np.count_nonzero(errors <= tol))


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


def _triangle_at(evaluation, xy):
    """(object name, triangle index within the object) of the nearest hit at pixel xy."""
    tri_img = getattr(evaluation, "triangle", None)
    offsets = getattr(evaluation, "offsets", None)
    if xy is None or tri_img is None or offsets is None:
        return None
    t = int(np.asarray(tri_img)[xy[1], xy[0]])
    if t < 0:
        return None
    o = int(np.searchsorted(offsets, t, side="right") - 1)
    names = getattr(evaluation, "object_names", ()) or ()
    name = names[o] if o < len(names) else f"object {o}"
    return name, t - int(offsets[o])


def _argmax_xy(err, mask):
    if not mask.any():
        return None
    flat = np.where(mask, err, -1.0)
    y, x = np.unravel_index(int(np.argmax(flat)), flat.shape)
    return int(x), int(y)


def _metrics(render, reference, coverage, tol, evaluation, name, cand, j=None):
    """Metrics of one whole image (a single band: the per-pixel errors are kept, so
    :meth:`Metrics.counts` can recount them at another tolerance)."""
    return _combine([_partial(render, reference, coverage, tol, evaluation, name, cand, j)],
                    tol, evaluation, keep=True)


def _partial(render, reference, coverage, tol, evaluation, name, cand, j=None):
    """One band's share of an image's metrics: counts, sums and extremes (positions in image
    rows, ``evaluation.row0`` on), which :func:`_combine` adds up over the bands."""
    if j is None:
        j = judge(render, reference, *_candidate_values(cand, name))
    row0 = getattr(evaluation, "row0", 0)
    finite = np.isfinite(j.best)
    obj_mask, bg_mask = coverage, ~coverage
    obj_err = j.best[obj_mask]
    bg_err = j.best[bg_mask]
    d2 = j.squared_errors(render)                 # per pixel, summed over channels
    d2[~finite] = np.inf
    best = np.where(finite, j.best, np.inf)

    def extreme(errors, mask):
        xy = _argmax_xy(best, mask)
        if xy is None:
            return None
        return float(errors.max()), (xy[0], xy[1] + row0), _triangle_at(evaluation, xy)

    bad = ~finite
    first_bad = None
    if bad.any():
        y, x = np.argwhere(bad)[0]
        first_bad = ((int(x), int(y) + row0), _triangle_at(evaluation, (int(x), int(y))))
    ties = getattr(evaluation, "ambiguous", None)
    edge = np.asarray(getattr(evaluation, "edge", np.zeros_like(coverage)), bool)
    second = j.second(tol)
    by_kind = {}
    if second.any() and cand is not None:
        kinds = np.asarray(cand.kind)[j.row[second]]
        for k, n in zip(*np.unique(kinds, return_counts=True)):
            by_kind[KIND_NAMES.get(int(k), f"kind {int(k)}")] = int(n)
    return dict(
        height=reference.shape[0], width=reference.shape[1],
        object_pixels=int(obj_mask.sum()), background_pixels=int(bg_mask.sum()),
        candidate_pixels=int(edge.sum()), object_d2=d2[obj_mask].sum(),
        background_d2=d2[bg_mask].sum(), within=_count_within(obj_err, tol),
        background_within=_count_within(bg_err, tol), nonfinite=int(bad.sum()),
        second=int(second.sum()), by_kind=by_kind, worst=extreme(obj_err, obj_mask),
        background_worst=extreme(bg_err, bg_mask), first_nonfinite=first_bad,
        ties=0 if ties is None else int((coverage & np.asarray(ties, bool)).sum()),
        arrays=(obj_err, bg_err, j))


def _combine(parts, tol, evaluation, keep=False):
    """:class:`Metrics` from the bands' :func:`_partial` shares, top to bottom. With ``keep``
    (one band: the whole image) the per-pixel errors stay in it for other tolerances."""
    def total(key):
        return sum(p[key] for p in parts)

    def first_max(key):
        found = [p[key] for p in parts if p[key] is not None]
        if not found:
            return None
        top = max(f[0] for f in found)
        return next(f for f in found if f[0] == top)    # the first such pixel, as argmax

    n_obj, n_bg = total("object_pixels"), total("background_pixels")
    # one band: the sum as numpy forms it over the whole image; more: the bands' sums added
    obj_d2 = parts[0]["object_d2"] if len(parts) == 1 else sum(float(p["object_d2"])
                                                                 for p in parts)
    bg_d2 = parts[0]["background_d2"] if len(parts) == 1 else sum(float(p["background_d2"])
                                                                    for p in parts)
    rmse = float(np.sqrt(obj_d2 / (3 * n_obj))) if n_obj else 0.0
    bg_rmse = float(np.sqrt(bg_d2 / (3 * n_bg))) if n_bg else 0.0
    worst, bg_worst = first_max("worst"), first_max("background_worst")
    bad = next((p["first_nonfinite"] for p in parts if p["first_nonfinite"] is not None), None)
    by_kind = {}
    for p in parts:
        for k, n in p["by_kind"].items():
            by_kind[k] = by_kind.get(k, 0) + n
    obj_err, bg_err, j = parts[0]["arrays"] if keep else (None, None, None)
    return Metrics(
        width=parts[0]["width"], height=total("height"), tol=float(tol),
        object_pixels=n_obj, background_pixels=n_bg,
        candidate_pixels=total("candidate_pixels"),
        max_abs=worst[0] if worst else 0.0, rmse=rmse, psnr=_psnr(rmse),
        within=total("within"),
        background_max_abs=bg_worst[0] if bg_worst else 0.0,
        background_rmse=bg_rmse, background_within=total("background_within"),
        nonfinite=total("nonfinite"), second_candidate_pixels=total("second"),
        second_by_kind=by_kind,
        worst=worst[1] if worst else None, worst_triangle=worst[2] if worst else None,
        background_worst=bg_worst[1] if bg_worst else None,
        first_nonfinite=bad[0] if bad else None,
        first_nonfinite_triangle=bad[1] if bad else None,
        tie_pixels=total("ties"),
        _object_errors=obj_err, _background_errors=bg_err,
        _second=None if j is None else (j.primary, j.best), _judgement=j)


def _psnr(rmse):
    if rmse == 0.0:
        return math.inf
    if not math.isfinite(rmse):
        return -math.inf
    return 20.0 * math.log10(PSNR_PEAK / rmse)


def compare(render, evaluation, tol, aovs=None):
    """Metrics of ``render`` against ``evaluation``.

    render : (H, W, 3) linear RGB (any float dtype)
    evaluation : an evaluate.Evaluation (uses image, coverage, edge, candidates, triangle ids
        and, for AOVs, the ambient/diffuse/specular arrays, all (H, W[, 3]))
    tol : max abs error allowed per pixel
    aovs : optional name → (H, W, 3) render AOVs; each present in the evaluation is judged the
        same way (against the candidates' own terms) and lands in ``Metrics.aovs``
    """
    return compare_bands([(render, aovs, evaluation)], tol, keep=True)


def compare_bands(bands, tol, on_band=None, keep=False):
    """:func:`compare`, band by band: ``bands`` yields (render (n, W, 3), render AOVs (name →
    (n, W, 3)) or None, evaluation of the same n rows), top to bottom
    (``evaluate.bands``). ``on_band(render, evaluation, judgement)`` is called with each
    band's final judgement of the combined image (the report's pictures are written from
    it). Memory holds one band: the metrics are sums, counts and extremes (``keep``: one
    band, whose per-pixel errors stay in the metrics for :meth:`Metrics.counts` at another
    tolerance)."""
    parts = {}
    evaluation = None
    # an AOV that is black on every band while the formula's term is not is "not written"
    # (the OSL backend's, a Cycles limit): reported as such, not judged
    written, needed = {}, {}
    for render, aovs, evaluation in bands:
        _check_shapes(render, evaluation)
        coverage = np.asarray(evaluation.coverage, dtype=bool)
        reference = np.asarray(evaluation.image, dtype=np.float64)
        images = {}
        for name, arr in (aovs or {}).items():
            ref = getattr(evaluation, name, None)
            if ref is None:
                continue
            arr = np.asarray(arr)
            if arr.shape != reference.shape:
                raise CompareError(f"the render's {name} AOV is {arr.shape[1]}x{arr.shape[0]}, "
                                   f"the scene renders {reference.shape[1]}x{reference.shape[0]}")
            images[name] = (arr, np.asarray(ref, np.float64))
        # ranges are asked for where the combined image fails only: the AOVs are diagnostics
        # (black under OSL), and a range found there would cost nine evaluations per pixel
        cand, j = _with_float32_ranges(evaluation, render, reference, tol)
        if j is None:
            j = judge(render, reference, *_candidate_values(cand, "image"))
        shares = {"image": _partial(render, reference, coverage, tol, evaluation, "image",
                                    cand, j)}
        for name, (arr, ref) in images.items():
            written[name] = written.get(name, False) or bool(np.any(arr))
            needed[name] = needed.get(name, False) or bool(np.any(np.abs(ref[coverage]) > tol))
            shares[name] = _partial(arr, ref, coverage, tol, evaluation, name, cand)
        for name, share in shares.items():
            if not keep:
                share["arrays"] = None     # the band's per-pixel errors go with the band
            parts.setdefault(name, []).append(share)
        if on_band is not None:
            on_band(render, evaluation, j)
    if evaluation is None:
        raise CompareError("nothing to compare: no rows")
    metrics = _combine(parts.pop("image"), tol, evaluation, keep)
    for name, p in parts.items():
        if not written[name] and needed[name]:
            metrics.unwritten_aovs.append(name)
        else:
            metrics.aovs[name] = _combine(p, tol, evaluation, keep)
    return metrics


def _with_float32_ranges(evaluation, render, reference, tol):
    """(candidates, judgement or None): the evaluation's candidates, plus, at the pixels none
    of them matches, the float32 ranges of their triangles (``Evaluation.float32_ranges``):
    asked for only there, since they cost nine evaluations of the formula per pixel. The
    judgement of the combined image comes back when it is final (no range was added)."""
    cand = getattr(evaluation, "candidates", None)
    j = judge(render, reference, *_candidate_values(cand, "image"))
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


# ---------------------------------------------------------------------------------------------
# heat-map

#: viridis (matplotlib's perceptually uniform map, CC0), sampled at 33 even points; linear
#: interpolation between them stays within 0.003 of the 256-entry table.
VIRIDIS = np.array([
    (0.2670, 0.0049, 0.3294), (0.2770, 0.0503, 0.3757), (0.2823, 0.0950, 0.4173),
    (0.2829, 0.1359, 0.4534), (0.2788, 0.1755, 0.4834), (0.2706, 0.2141, 0.5071),
    (0.2590, 0.2515, 0.5247), (0.2450, 0.2877, 0.5373), (0.2297, 0.3224, 0.5457),
    (0.2143, 0.3556, 0.5512), (0.1994, 0.3876, 0.5546), (0.1856, 0.4186, 0.5568),
    (0.1727, 0.4488, 0.5579), (0.1607, 0.4785, 0.5581), (0.1490, 0.5081, 0.5573),
    (0.1378, 0.5375, 0.5549), (0.1276, 0.5669, 0.5506), (0.1206, 0.5964, 0.5436),
    (0.1206, 0.6258, 0.5335), (0.1323, 0.6550, 0.5197), (0.1579, 0.6838, 0.5017),
    (0.1966, 0.7118, 0.4792), (0.2461, 0.7389, 0.4520), (0.3041, 0.7647, 0.4199),
    (0.3692, 0.7889, 0.3829), (0.4401, 0.8111, 0.3410), (0.5160, 0.8312, 0.2943),
    (0.5958, 0.8487, 0.2433), (0.6785, 0.8637, 0.1895), (0.7624, 0.8764, 0.1371),
    (0.8456, 0.8873, 0.0997), (0.9261, 0.8973, 0.1041), (0.9932, 0.9062, 0.1439),
])

#: Marks, none of them in viridis, so they cannot hide among the errors.
FAILED_COLOUR = (1.0, 0.0, 0.0)      # red: beyond the tolerance of every candidate
SECOND_COLOUR = (1.0, 1.0, 1.0)      # white: within tolerance of a second candidate only
NONFINITE_COLOUR = (1.0, 0.0, 1.0)   # magenta: NaN or inf in the render

#: The heat-map spans this many decades below and above the tolerance (log scale), so the
#: tolerance always sits at the middle colour and maps from different runs read the same.
DECADES = 2


def colormap(t):
    """t in [0, 1] (any shape) → viridis RGB in [0, 1], shape + (3,)."""
    t = np.clip(np.asarray(t, dtype=np.float64), 0.0, 1.0)
    pos = t * (len(VIRIDIS) - 1)
    i = np.minimum(pos.astype(np.int64), len(VIRIDIS) - 2)
    f = (pos - i)[..., None]
    return VIRIDIS[i] * (1 - f) + VIRIDIS[i + 1] * f


def error_scale(err, tol):
    """Map errors to [0, 1] on a log scale from tol·10^-DECADES (0) to tol·10^DECADES (1)."""
    lo = math.log10(tol) - DECADES
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (np.log10(np.maximum(err, 10.0 ** (lo - 1))) - lo) / (2 * DECADES)
    return np.clip(t, 0.0, 1.0)


# A 3×5 bitmap font for the legend's labels (rows top to bottom, 3 bits each, MSB left).
_FONT = {
    "0": (7, 5, 5, 5, 7), "1": (2, 6, 2, 2, 7), "2": (7, 1, 7, 4, 7), "3": (7, 1, 7, 1, 7),
    "4": (5, 5, 7, 1, 1), "5": (7, 4, 7, 1, 7), "6": (7, 4, 7, 5, 7), "7": (7, 1, 1, 2, 2),
    "8": (7, 5, 7, 5, 7), "9": (7, 5, 7, 1, 7), "e": (0, 7, 7, 4, 7), "-": (0, 0, 7, 0, 0),
    "+": (0, 2, 7, 2, 0), ".": (0, 0, 0, 0, 2), "t": (2, 7, 2, 2, 3), "o": (0, 0, 7, 5, 7),
    "l": (6, 2, 2, 2, 7), " ": (0, 0, 0, 0, 0), "<": (1, 2, 4, 2, 1), ">": (4, 2, 1, 2, 4),
    "=": (0, 7, 0, 7, 0), "a": (0, 6, 1, 7, 7), "d": (1, 1, 7, 5, 7), "f": (3, 4, 6, 4, 4),
    "i": (2, 0, 2, 2, 2), "n": (0, 6, 5, 5, 5),
}


def _draw_text(canvas, text, x, y, scale=2, colour=(1.0, 1.0, 1.0)):
    """Draw ``text`` with its top-left at (x, y) into a float (H, W, 3) canvas (clipped)."""
    h, w = canvas.shape[:2]
    for k, ch in enumerate(text):
        rows = _FONT.get(ch, _FONT[" "])
        for r, bits in enumerate(rows):
            for c in range(3):
                if bits & (4 >> c):
                    y0, x0 = y + r * scale, x + (4 * k + c) * scale
                    if 0 <= y0 < h and 0 <= x0 < w:
                        canvas[y0:min(y0 + scale, h), x0:min(x0 + scale, w)] = colour


def _label(value):
    exp = math.floor(math.log10(value) + 1e-9)
    mant = value / 10.0 ** exp
    return f"1e{exp}" if abs(mant - 1) < 1e-6 else f"{mant:.0f}e{exp}"


def heatmap(render, evaluation, tol, judgement=None):
    """The error heat-map with its colour bar: (H', W', 3) uint8 display colours.

    Each pixel shows its error (to its best candidate) on a log scale centred on ``tol``
    (viridis: dark = tiny, yellow = 100× the tolerance); pixels beyond the tolerance of every
    candidate red, pixels within it only for a second candidate white, NaN/inf pixels magenta.
    Small images are enlarged (nearest neighbour) so the legend fits. To the right: the colour
    bar with decade labels and a white tick at the tolerance, and the three marks' swatches.
    (:class:`Heatmap` makes it band by band.)
    """
    _check_shapes(render, evaluation)
    j = judgement
    if j is None:
        reference = np.asarray(evaluation.image, dtype=np.float64)
        cand, j = _with_float32_ranges(evaluation, render, reference, tol)
        if j is None:
            j = judge(render, reference, *_candidate_values(cand, "image"))
    h, w = j.best.shape
    maker = Heatmap(w, h, tol)
    return np.concatenate([maker.rows(j), maker.tail()])


def _display(canvas):
    """Float display colours → uint8."""
    return np.round(np.clip(canvas, 0, 1) * 255).astype(np.uint8)


class Heatmap:
    """:func:`heatmap` band by band, for an image of ``width`` × ``height`` pixels judged at
    ``tol``: :meth:`rows` (the canvas rows of one band's judgement, top to bottom), then
    :meth:`tail` (the rows below the image when the legend is taller). ``shape`` is the
    canvas's (H', W'). The legend is made once (a few bytes per canvas row)."""

    def __init__(self, width, height, tol):
        self.tol = tol
        self.k = k = max(1, min(8, 256 // height))
        self.w, self.h = w, h = width * k, height * k
        font = 2  # glyph pixels are font × font: 3×5 glyphs become 6×10
        marks = (("fail", FAILED_COLOUR), ("2nd", SECOND_COLOUR), ("nan", NONFINITE_COLOUR))
        swatch_h = len(marks) * (5 * font + 6) + 4
        canvas_h = max(h, 160 + swatch_h)
        top, bottom = 5 * font // 2 + 4, canvas_h - swatch_h - (5 * font // 2 + 4)
        lo = math.log10(tol) - DECADES

        def y_of(value):
            return int(round(top + (1 - (math.log10(value) - lo) / (2 * DECADES))
                             * (bottom - top - 1)))

        labels = []  # (y, text): decade ticks, the tolerance's one says "tol"
        y_tol = y_of(tol)
        tol_is_decade = abs(math.log10(tol) - round(math.log10(tol))) < 1e-9
        if not tol_is_decade:
            labels.append((y_tol, f"{_label(tol)} tol"))
        for d in range(math.ceil(lo - 1e-9), math.floor(lo + 2 * DECADES + 1e-9) + 1):
            y = y_of(10.0 ** d)
            if tol_is_decade and d == round(math.log10(tol)):
                labels.append((y, f"1e{d} tol"))
            elif tol_is_decade or abs(y - y_tol) > 6 * font:
                labels.append((y, f"1e{d}"))
        text_w = max(len(t) for _, t in labels) * 4 * font
        bar_x = 8          # in the legend, which starts at the image's right edge
        legend = np.full((canvas_h, bar_x + 16 + 4 + text_w + 6, 3), 0.1)
        # the colour bar: high errors at the top
        t = np.linspace(1.0, 0.0, bottom - top)
        legend[top:bottom, bar_x:bar_x + 16] = colormap(t)[:, None, :]
        for y, text in labels:
            legend[y, bar_x + 12:bar_x + 20] = 1.0
            _draw_text(legend, text, bar_x + 22, y - 5 * font // 2, font)
        legend[y_tol, bar_x - 4:bar_x + 20] = 1.0  # the tolerance line crosses the whole bar
        y = bottom + 5 * font // 2 + 8
        for text, colour in marks:
            legend[y:y + 5 * font, bar_x:bar_x + 16] = colour
            _draw_text(legend, text, bar_x + 22, y, font)
            y += 5 * font + 6
        self.legend = _display(legend)
        self.shape = (canvas_h, w + legend.shape[1])
        self._y = 0

    def rows(self, j):
        """The canvas rows of the next band: :class:`Judgement` ``j`` of (n, width) pixels →
        (n·k, W', 3) uint8."""
        tol = self.tol
        finite = np.isfinite(j.best)
        rgb = colormap(error_scale(np.where(finite, j.best, 0.0), tol))
        rgb[j.second(tol)] = SECOND_COLOUR
        rgb[finite & (j.best > tol)] = FAILED_COLOUR
        rgb[~finite] = NONFINITE_COLOUR
        k = self.k
        rgb = _display(np.repeat(np.repeat(rgb, k, axis=0), k, axis=1))
        y0, self._y = self._y, self._y + len(rgb)
        return np.concatenate([rgb, self.legend[y0:self._y]], axis=1)

    def tail(self):
        """The canvas rows below the image (the legend's, where it is taller), (m, W', 3)."""
        rest = self.legend[self.h:]
        blank = _display(np.full((len(rest), self.w, 3), 0.1))
        return np.concatenate([blank, rest], axis=1)


# ---------------------------------------------------------------------------------------------
# reports


def report(metrics, *, render_path=None, scene_path=None, evaluation=None, engine=None,
           extra=None):
    """The JSON-ready report: the metrics plus where they came from."""
    doc = {"render": None if render_path is None else str(render_path),
           "scene": None if scene_path is None else str(scene_path),
           "engine": engine, **metrics.to_dict()}
    if evaluation is not None:
        doc["evaluation"] = {"timings": dict(getattr(evaluation, "timings", {}) or {}),
                             "evaluations": dict(getattr(evaluation, "evaluations", {}) or {})}
    if extra:
        doc.update(extra)
    return _jsonable(doc)


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    return x


def write_report(folder, render, evaluation, metrics, doc, *, images=None,
                 reference_exr=False):
    """Write a report folder, as Blender's and OSL's render tests do.

    Always ``report.json`` and ``diff.png`` (the heat-map); with ``images`` (default: when the
    render failed) also ``render.png`` and ``reference.png``, and with ``reference_exr`` as
    well the evaluator's float image with its AOVs, ``reference.exr``. Returns the list of
    written paths. (:class:`ReportWriter` writes one band by band.)
    """
    if images is None:
        images = not doc.get("passed", False)
    h, w = np.asarray(evaluation.image).shape[:2]
    out = ReportWriter(folder, w, h, metrics.tol, tuple(evaluation_aovs(evaluation)),
                       pictures=images, reference_exr=reference_exr)
    try:
        j = metrics._judgement
        if j is None:
            reference = np.asarray(evaluation.image, dtype=np.float64)
            cand, j = _with_float32_ranges(evaluation, render, reference, metrics.tol)
            if j is None:
                j = judge(render, reference, *_candidate_values(cand, "image"))
        out.add(render, evaluation, j)
    except BaseException:
        out.abort()
        raise
    return out.finish(doc, images)


#: The report's image files in the order they are written and listed.
PICTURES = ("diff.png", "render.png", "reference.png", "reference.exr")


class ReportWriter:
    """A report folder (:func:`write_report`) written band by band, as the bands are judged:
    :meth:`add` per band (``compare_bands``' ``on_band``), then :meth:`finish` with the
    report. With ``pictures`` the render and the reference are written too (PNG; with
    ``reference_exr`` the reference's float EXR besides), and kept by :meth:`finish` when it is
    told to (or, by default, when the render failed); without, only the heat-map. Nothing is in
    place until :meth:`finish`; :meth:`abort` leaves no file.

    The images are encoded and written on a thread of their own while the next band is
    evaluated and judged (OpenImageIO's writes release the GIL); at most ``QUEUED`` bands wait
    for it, so memory still holds a few bands."""

    #: Bands handed to the writing thread and not yet written, at most.
    QUEUED = 2

    def __init__(self, folder, width, height, tol, aov_names=(), pictures=True,
                 reference_exr=False):
        from . import imageio

        self.folder = Path(folder)
        self.heat = Heatmap(width, height, tol)
        self.writers = {}
        self._thread = None
        try:
            self.writers["diff.png"] = imageio.PngWriter(self.folder / "diff.png",
                                                         self.heat.shape[1], self.heat.shape[0])
            if pictures:
                self.writers["render.png"] = imageio.PngWriter(self.folder / "render.png",
                                                               width, height)
                self.writers["reference.png"] = imageio.PngWriter(
                    self.folder / "reference.png", width, height)
                if reference_exr:
                    self.writers["reference.exr"] = imageio.ExrWriter(
                        self.folder / "reference.exr", width, height, aov_names)
        except BaseException:
            self.abort()
            raise
        self._thread = _Worker(self.QUEUED)

    def add(self, render, evaluation, judgement):
        """The next band: the render's rows, their evaluation and its judgement (kept as they
        are until written: the caller does not change them)."""
        self._thread.submit(self._write_band, render, evaluation, judgement)

    def _write_band(self, render, evaluation, judgement):
        w = self.writers
        w["diff.png"].write(self.heat.rows(judgement))
        if "render.png" in w:
            w["render.png"].write(render)
            w["reference.png"].write(evaluation.image)
        if "reference.exr" in w:
            w["reference.exr"].write(evaluation.image, evaluation_aovs(evaluation))

    def finish(self, doc, images=None):
        """Close the images (keeping the pictures when ``images``, default: when the render
        failed) and write ``report.json``; returns the written paths."""
        if images is None:
            images = not doc.get("passed", False)
        written = []
        try:
            self._thread.submit(lambda: self.writers["diff.png"].write(self.heat.tail()))
            self._thread.join()
            for name in PICTURES:
                writer = self.writers.pop(name, None)
                if writer is None:
                    continue
                if name == "diff.png" or images:
                    writer.close()
                    written.append(self.folder / name)
                else:
                    writer.abort()
        except BaseException:
            self.abort()
            raise
        path = self.folder / "report.json"
        # a name of this write's own: two runs writing one folder at once never share it
        handle, tmp = tempfile.mkstemp(prefix=".report.json.partial-", dir=self.folder)
        try:
            with os.fdopen(handle, "w", encoding="utf-8") as f:
                json.dump({**doc, "files": [p.name for p in written] + ["report.json"]}, f,
                          indent=1, allow_nan=False)
            os.chmod(tmp, 0o644 & ~_umask())
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        written.append(path)
        return written

    def abort(self):
        """Give up: the images not yet in place are removed."""
        if self._thread is not None:
            self._thread.stop()
        for writer in self.writers.values():
            writer.abort()
        self.writers = {}


class _Worker:
    """One thread running the calls :meth:`submit` gives it, in order; at most ``queued`` wait.
    The first exception is raised again by the next :meth:`submit` or by :meth:`join`; the
    calls after it are dropped."""

    def __init__(self, queued):
        self._jobs = queue.Queue(maxsize=queued)
        self._error = None
        self._thread = threading.Thread(target=self._run, name="phong-report", daemon=True)
        self._thread.start()

    def _run(self):
        while True:
            job = self._jobs.get()
            if job is None:
                return
            if self._error is None:
                try:
                    job[0](*job[1])
                except BaseException as exc:  # handed to the caller's thread
                    self._error = exc

    def _raise(self):
        if self._error is not None:
            error, self._error = self._error, None
            raise error

    def submit(self, fn, *args):
        self._raise()
        if not self._thread.is_alive():
            raise RuntimeError("the report's writing thread has stopped")
        self._jobs.put((fn, args))

    def join(self):
        """Wait until every call ran; raises the first exception of one."""
        if self._thread.is_alive():
            self._jobs.put(None)
            self._thread.join()
        self._raise()

    def stop(self):
        """Drop what waits and end the thread (its current call finishes first)."""
        self._error = self._error or _Stopped()
        while True:
            try:
                self._jobs.get_nowait()
            except queue.Empty:
                break
        if self._thread.is_alive():
            self._jobs.put(None)
            self._thread.join()
        self._error = None


class _Stopped(Exception):
    """Marks a stopped worker: the calls still queued are dropped."""


def _umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask


def evaluation_aovs(evaluation):
    """The evaluation's AOV images, name → (H, W, 3), for those it has."""
    out = {}
    for name in AOV_NAMES:
        arr = getattr(evaluation, name, None)
        if arr is not None:
            out[name] = arr
    return out
