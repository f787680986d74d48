"""The metrics of one judged image (the combined render or one AOV): counts, sums and extremes
band by band (:func:`partial`), added up over the bands (:func:`combine`) into
:class:`Metrics`, whose :meth:`Metrics.summary` is the verdict's one line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .evaluate import KIND_NAMES
from .judgement import Judgement, _candidate_values, judge

#: PSNR peak: 1.0, the display white of a linear image (values may exceed it; PSNR is a summary).
PSNR_PEAK = 1.0

#: Machine ids of the pass rules, in the order they are checked (``Metrics.rule``).
RULES = ("nonfinite", "beyond_tolerance", "background")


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
    _object_errors: np.ndarray | None = field(default=None, repr=False, compare=False)
    _background_errors: np.ndarray | None = field(default=None, repr=False, compare=False)
    _second: tuple | None = field(default=None, repr=False, compare=False)
    _judgement: Judgement | None = field(default=None, repr=False, compare=False)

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


def _partial(render, reference, coverage, tol, evaluation, name, cand, j=None, kernels=None,
             arrays=True):
    """One band's share of an image's metrics: counts, sums and extremes (positions in image
    rows, ``evaluation.row0`` on), which :func:`_combine` adds up over the bands.
    ``kernels``: the compiled judgement (``_verdict_kernels``), the same numbers in one pass;
    ``arrays``: keep the per-pixel errors (for :meth:`Metrics.counts` at another
    tolerance)."""
    if j is None:
        j = judge(render, reference, *_candidate_values(cand, name), kernels=kernels)
    if kernels is not None:
        share = _compiled_partial(render, coverage, tol, evaluation, cand, j, kernels, arrays)
        if share is not None:
            return share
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


def _compiled_partial(render, coverage, tol, evaluation, cand, j, kernels, arrays):
    """:func:`_partial`'s share from ``kernels.tally`` (one pass), or None where a pixel's
    best error is NaN (numpy's extremes follow NaN rules of their own: the numpy code then)."""
    coverage = np.ascontiguousarray(coverage, dtype=bool)
    h, w = coverage.shape
    edge = getattr(evaluation, "edge", None)
    edge = np.zeros((h, w), bool) if edge is None else np.ascontiguousarray(edge, dtype=bool)
    ties = getattr(evaluation, "ambiguous", None)
    has_ties = ties is not None
    ties = np.ascontiguousarray(ties, dtype=bool) if has_ties else edge
    best = np.ascontiguousarray(j.best, np.float64)
    primary = np.ascontiguousarray(j.primary, np.float64)
    d2 = np.ascontiguousarray(j.squared_errors(render, copy=False), np.float64)
    obj_d2, bg_d2 = np.empty(h * w), np.empty(h * w)
    counts, tops = kernels.tally(best, primary, d2, coverage, edge, ties, has_ties, float(tol),
                                 obj_d2, bg_d2)
    (n_obj, n_bg, within, bg_within, bad, second, n_edge, n_ties, at_obj, at_bg, first_bad,
     nan) = (int(c) for c in counts)
    if nan:
        return None
    row0 = getattr(evaluation, "row0", 0)

    def extreme(at, top):
        if at < 0:
            return None
        y, x = divmod(at, w)
        return float(top), (x, y + row0), _triangle_at(evaluation, (x, y))

    first = None
    if first_bad >= 0:
        y, x = divmod(first_bad, w)
        first = ((x, y + row0), _triangle_at(evaluation, (x, y)))
    by_kind = {}
    if second and cand is not None:
        kinds = np.asarray(cand.kind)[j.row[j.second(tol)]]
        for k, n in zip(*np.unique(kinds, return_counts=True)):
            by_kind[KIND_NAMES.get(int(k), f"kind {int(k)}")] = int(n)
    # the sums numpy forms over d2[mask], from the same values in the same order
    return dict(
        height=h, width=w, object_pixels=n_obj, background_pixels=n_bg,
        candidate_pixels=n_edge, object_d2=obj_d2[:n_obj].sum(),
        background_d2=bg_d2[:n_bg].sum(), within=within, background_within=bg_within,
        nonfinite=bad, second=second, by_kind=by_kind,
        worst=extreme(at_obj, tops[0]), background_worst=extreme(at_bg, tops[1]),
        first_nonfinite=first, ties=0 if not has_ties else n_ties,
        arrays=(j.best[coverage], j.best[~coverage], j) if arrays else (None, None, j))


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
