"""Compare a render with the evaluator: metrics on non-edge pixels, an error heat-map, a report.

Pixels are split by the evaluation's masks (all (H, W) bool):

- *object pixels* ``coverage & ~edge``: the render must match the formula there;
- *background pixels* ``~coverage & ~edge``: must show the background colour (an object the
  evaluator does not know about shows up here);
- *edge pixels* ``edge``: a pixel centre within ``EDGE_PIXELS`` of a triangle edge or silhouette,
  where Blender may legitimately hit the neighbouring triangle; counted, never judged.

The error of a pixel is its largest absolute channel difference (linear RGB). A render passes
when it has no NaN/inf pixel and at least ``min_share`` of the object pixels, and of the
background pixels, are within the tolerance (``MIN_WITHIN_SHARE`` = 99% by default).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .tolerances import CYCLES_MAX_ABS, EEVEE_MAX_ABS, MIN_WITHIN_SHARE

AOV_NAMES = ("ambient", "diffuse", "specular")

#: PSNR peak: 1.0, the display white of a linear image (values may exceed it; PSNR is a summary).
PSNR_PEAK = 1.0


class CompareError(ValueError):
    """The render and the scene cannot be compared (size mismatch, wrong shapes)."""


def default_tolerance(engine):
    """The max abs error a study render from ``engine`` is allowed (tolerances.py)."""
    return EEVEE_MAX_ABS if str(engine).lower() == "eevee" else CYCLES_MAX_ABS


# ---------------------------------------------------------------------------------------------
# metrics


@dataclass
class Metrics:
    """Agreement of one image (the combined render or one AOV) with the evaluator.

    Errors are max-over-channels absolute differences in linear RGB. ``max_abs``, ``rmse``
    (over pixels × channels) and ``psnr`` (dB, peak ``PSNR_PEAK``; inf when identical) are over
    the non-edge object pixels; the ``background_*`` ones over the non-edge background pixels.
    ``worst`` is the (x, y) of the largest object-pixel error, x right, y down from the top-left.
    """

    width: int
    height: int
    tol: float
    object_pixels: int  # all covered pixels, edge or not
    compared_pixels: int  # covered and not edge: the judged object pixels
    edge_pixels: int  # edge pixels, object or background
    background_pixels: int  # not covered and not edge
    max_abs: float
    rmse: float
    psnr: float
    within: int  # judged object pixels with error <= tol
    background_max_abs: float
    background_rmse: float
    background_within: int
    nonfinite: int  # render pixels (whole image) with a NaN or inf channel
    worst: tuple | None = None
    tie_pixels: int = 0  # object pixels excused as float32 terminator ties (within edge_pixels)
    aovs: dict = field(default_factory=dict)  # AOV name → Metrics
    _object_errors: np.ndarray = field(default=None, repr=False, compare=False)
    _background_errors: np.ndarray = field(default=None, repr=False, compare=False)

    @property
    def share_within(self):
        """Share of the judged object pixels within ``tol`` (1.0 when there are none)."""
        return self.within / self.compared_pixels if self.compared_pixels else 1.0

    @property
    def background_share_within(self):
        return self.background_within / self.background_pixels if self.background_pixels else 1.0

    @property
    def non_edge_share(self):
        """Share of object pixels that are judged (not edge pixels). Terminator ties are left
        out of the count: they are a property of the scene (a light in a surface's plane), not
        of how finely the renderer places edges, and can cover a whole surface."""
        total = self.object_pixels - self.tie_pixels
        return self.compared_pixels / total if total else 1.0

    def shares(self, tol):
        """(object share, background share) within ``tol``: recounted from the stored errors."""
        if tol == self.tol or self._object_errors is None:
            return self.share_within, self.background_share_within
        obj = _count_within(self._object_errors, tol)
        bg = _count_within(self._background_errors, tol)
        return (obj / self.compared_pixels if self.compared_pixels else 1.0,
                bg / self.background_pixels if self.background_pixels else 1.0)

    def passed(self, tol=None, min_share=MIN_WITHIN_SHARE):
        """True when no pixel is NaN/inf, the judged (non-edge) pixels cover at least
        ``min_share`` of the object pixels, and *every* judged pixel, object and background, is
        within ``tol`` (default: the tolerance the metrics were made with).

        Stricter than Blender's render tests (a fail percentage of 1%): we know the exact answer,
        so the only pixels excused are the edge pixels, where a renderer may pick the neighbour.
        """
        tol = self.tol if tol is None else tol
        obj, bg = self.shares(tol)
        return (self.nonfinite == 0 and self.non_edge_share >= min_share
                and obj >= 1.0 and bg >= 1.0)

    def to_dict(self, min_share=MIN_WITHIN_SHARE):
        """JSON-ready dict (inf PSNR as null: JSON has no infinity)."""
        d = {
            "passed": self.passed(min_share=min_share),
            "width": self.width, "height": self.height, "tolerance": self.tol,
            "min_share": min_share,
            "object_pixels": self.object_pixels, "compared_pixels": self.compared_pixels,
            "edge_pixels": self.edge_pixels, "background_pixels": self.background_pixels,
            "non_edge_share": self.non_edge_share, "tie_pixels": self.tie_pixels,
            "max_abs": self.max_abs, "rmse": self.rmse, "psnr": _finite_or_none(self.psnr),
            "within": self.within, "share_within": self.share_within,
            "background_max_abs": self.background_max_abs,
            "background_rmse": self.background_rmse,
            "background_within": self.background_within,
            "background_share_within": self.background_share_within,
            "nonfinite": self.nonfinite,
            "worst": None if self.worst is None else {"x": self.worst[0], "y": self.worst[1]},
        }
        if self.aovs:
            d["aovs"] = {k: v.to_dict(min_share) for k, v in self.aovs.items()}
        return d

    def summary(self):
        """One line for people: max error, share within tolerance, counts."""
        verdict = "PASS" if self.passed() else "FAIL"
        return (f"{verdict}: max abs {self.max_abs:.3g} (tol {self.tol:g}), "
                f"{self.share_within:.2%} of {self.compared_pixels} object pixels within, "
                f"RMSE {self.rmse:.3g}, PSNR {_fmt_psnr(self.psnr)}, background max abs "
                f"{self.background_max_abs:.3g} over {self.background_pixels} px, "
                f"{self.edge_pixels} edge px skipped"
                + (f" ({self.tie_pixels} of them terminator ties)" if self.tie_pixels else "")
                + f", {self.nonfinite} NaN/inf px")


def _finite_or_none(x):
    return x if math.isfinite(x) else None


def _fmt_psnr(x):
    return "inf dB" if math.isinf(x) else f"{x:.1f} dB"


def _count_within(sorted_errors, tol):
    return int(np.searchsorted(sorted_errors, tol, side="right"))


def pixel_errors(render, reference):
    """(H, W) float64 max-over-channels |render − reference|; NaN where the render is not
    finite."""
    render = np.asarray(render, dtype=np.float64)
    reference = np.asarray(reference, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        err = np.abs(render - reference).max(axis=2)
    err[~np.isfinite(render).all(axis=2)] = np.nan
    return err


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


def _metrics(render, reference, coverage, edge, tol, ties=None):
    h, w = reference.shape[:2]
    err = pixel_errors(render, reference)
    finite = np.isfinite(err)
    obj_mask = coverage & ~edge
    bg_mask = ~coverage & ~edge
    # NaN/inf pixels count as infinitely wrong wherever they are.
    judged = np.where(finite, err, np.inf)
    obj_err = np.sort(judged[obj_mask])
    bg_err = np.sort(judged[bg_mask])
    sq = np.where(finite[..., None], (np.asarray(render, np.float64) - reference) ** 2, np.inf)
    rmse = float(np.sqrt(sq[obj_mask].mean())) if obj_err.size else 0.0
    bg_rmse = float(np.sqrt(sq[bg_mask].mean())) if bg_err.size else 0.0
    worst = None
    if obj_err.size:
        flat = np.where(obj_mask, judged, -1.0)
        y, x = np.unravel_index(int(np.argmax(flat)), flat.shape)
        worst = (int(x), int(y))
    return Metrics(
        width=w, height=h, tol=float(tol),
        object_pixels=int(coverage.sum()), compared_pixels=int(obj_mask.sum()),
        edge_pixels=int(edge.sum()), background_pixels=int(bg_mask.sum()),
        max_abs=float(obj_err[-1]) if obj_err.size else 0.0, rmse=rmse,
        psnr=_psnr(rmse),
        within=_count_within(obj_err, tol),
        background_max_abs=float(bg_err[-1]) if bg_err.size else 0.0,
        background_rmse=bg_rmse, background_within=_count_within(bg_err, tol),
        nonfinite=int((~finite).sum()), worst=worst,
        tie_pixels=0 if ties is None else int((coverage & ties).sum()),
        _object_errors=obj_err, _background_errors=bg_err)


def _psnr(rmse):
    if rmse == 0.0:
        return math.inf
    if not math.isfinite(rmse):
        return -math.inf
    return 20.0 * math.log10(PSNR_PEAK / rmse)


def compare(render, evaluation, tol, aovs=None):
    """Metrics of ``render`` against ``evaluation``.

    render : (H, W, 3) linear RGB (any float dtype)
    evaluation : an evaluate.Evaluation (uses image, coverage, edge and, for AOVs, the
        ambient/diffuse/specular arrays, all (H, W[, 3]))
    tol : max abs error allowed per pixel
    aovs : optional name → (H, W, 3) render AOVs; each present in the evaluation is compared
        on the same pixels and lands in ``Metrics.aovs``
    """
    _check_shapes(render, evaluation)
    coverage = np.asarray(evaluation.coverage, dtype=bool)
    edge = np.asarray(evaluation.edge, dtype=bool)
    ties = getattr(evaluation, "ambiguous", None)
    ties = None if ties is None else np.asarray(ties, dtype=bool) & edge
    reference = np.asarray(evaluation.image, dtype=np.float64)
    metrics = _metrics(render, reference, coverage, edge, tol, ties)
    for name, arr in (aovs or {}).items():
        ref = getattr(evaluation, name, None)
        if ref is None:
            continue
        arr = np.asarray(arr)
        if arr.shape != reference.shape:
            raise CompareError(f"the render's {name} AOV is {arr.shape[1]}x{arr.shape[0]}, the "
                               f"scene renders {reference.shape[1]}x{reference.shape[0]}")
        metrics.aovs[name] = _metrics(arr, np.asarray(ref, np.float64), coverage, edge, tol,
                                      ties)
    return metrics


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

EDGE_GREY = (0.5, 0.5, 0.5)
NONFINITE_COLOUR = (1.0, 0.0, 1.0)  # magenta: not in viridis, so a NaN pixel cannot hide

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
    "=": (0, 7, 0, 7, 0),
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


def heatmap(render, evaluation, tol):
    """The error heat-map with its colour bar: (H', W', 3) uint8 display colours.

    Each pixel shows its error on a log scale centred on ``tol`` (viridis: dark = tiny, yellow
    = 100× the tolerance or more); edge pixels grey, NaN/inf pixels magenta. Small images are
    enlarged (nearest neighbour) so the legend fits. To the right: the colour bar with decade
    labels and a white tick at the tolerance.
    """
    _check_shapes(render, evaluation)
    err = pixel_errors(render, np.asarray(evaluation.image, dtype=np.float64))
    rgb = colormap(error_scale(np.nan_to_num(err, nan=0.0), tol))
    rgb[np.asarray(evaluation.edge, bool)] = EDGE_GREY
    rgb[~np.isfinite(err)] = NONFINITE_COLOUR
    h, w = err.shape
    k = max(1, min(8, 256 // h))
    rgb = np.repeat(np.repeat(rgb, k, axis=0), k, axis=1)
    h, w = rgb.shape[:2]

    font = 2  # glyph pixels are font × font: 3×5 glyphs become 6×10
    canvas_h = max(h, 160)
    top, bottom = 5 * font // 2 + 4, canvas_h - (5 * font // 2 + 4)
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
    bar_x = w + 8
    canvas = np.full((canvas_h, bar_x + 16 + 4 + text_w + 6, 3), 0.1)
    canvas[:h, :w] = rgb
    # the colour bar: high errors at the top
    t = np.linspace(1.0, 0.0, bottom - top)
    canvas[top:bottom, bar_x:bar_x + 16] = colormap(t)[:, None, :]
    for y, text in labels:
        canvas[y, bar_x + 12:bar_x + 20] = 1.0
        _draw_text(canvas, text, bar_x + 22, y - 5 * font // 2, font)
    canvas[y_tol, bar_x - 4:bar_x + 20] = 1.0  # the tolerance line crosses the whole bar
    return np.round(np.clip(canvas, 0, 1) * 255).astype(np.uint8)


# ---------------------------------------------------------------------------------------------
# reports


def report(metrics, *, render_path=None, scene_path=None, evaluation=None, engine=None,
           min_share=MIN_WITHIN_SHARE, extra=None):
    """The JSON-ready report: the metrics plus where they came from."""
    doc = {"render": None if render_path is None else str(render_path),
           "scene": None if scene_path is None else str(scene_path),
           "engine": engine, **metrics.to_dict(min_share)}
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


def write_report(folder, render, evaluation, metrics, doc, *, images=None):
    """Write a report folder, as Blender's and OSL's render tests do.

    Always ``report.json`` and ``diff.png`` (the heat-map); with ``images`` (default: when the
    render failed) also ``render.png``, ``reference.png`` and ``reference.exr``. Returns the
    list of written paths.
    """
    from . import imageio

    folder = Path(folder)
    if images is None:
        images = not doc.get("passed", False)
    written = []
    imageio.write_png(folder / "diff.png", heatmap(render, evaluation, metrics.tol))
    written.append(folder / "diff.png")
    if images:
        imageio.write_png(folder / "render.png", render)
        imageio.write_png(folder / "reference.png", evaluation.image)
        imageio.write_exr(folder / "reference.exr", evaluation.image, evaluation_aovs(evaluation))
        written += [folder / "render.png", folder / "reference.png", folder / "reference.exr"]
    path = folder / "report.json"
    tmp = path.with_name(".report.json.partial")
    with open(tmp, "w", encoding="utf-8") as f:
        json.dump({**doc, "files": [p.name for p in written] + ["report.json"]}, f, indent=1,
                  allow_nan=False)
    tmp.replace(path)
    written.append(path)
    return written


def evaluation_aovs(evaluation):
    """The evaluation's AOV images, name → (H, W, 3), for those it has."""
    out = {}
    for name in AOV_NAMES:
        arr = getattr(evaluation, name, None)
        if arr is not None:
            out[name] = arr
    return out
