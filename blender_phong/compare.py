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

import numpy as np

# The verdict's parts, each in a module of its own; importable from here as before.
from .heatmap import (
    DECADES,
    FAILED_COLOUR,
    NONFINITE_COLOUR,
    SECOND_COLOUR,
    VIRIDIS,
    Heatmap,
    colormap,
    error_scale,
    heatmap,
)
from .judgement import (
    CompareError,
    Judgement,
    _candidate_values,
    _check_shapes,
    _with_float32_ranges,
    compiled,
    judge,
)
from .metrics import PSNR_PEAK, RULES, Metrics, _combine, _partial, _sci
from .report_files import PICTURES, ReportWriter, evaluation_aovs, report, write_report
from .tolerances import CYCLES_MAX_ABS, EEVEE_MAX_ABS

__all__ = ["CYCLES_MAX_ABS", "DECADES", "EEVEE_MAX_ABS", "FAILED_COLOUR", "NONFINITE_COLOUR",
           "PICTURES", "PSNR_PEAK", "RULES", "SECOND_COLOUR", "VIRIDIS", "CompareError",
           "Heatmap", "Judgement", "Metrics", "ReportWriter", "colormap", "compare",
           "compare_bands", "default_tolerance", "error_scale", "evaluation_aovs", "heatmap",
           "judge", "report", "write_report", "_sci"]


def default_tolerance(engine):
    """The max abs error a study render from ``engine`` is allowed (tolerances.py): the one
    place the per-engine tolerance is chosen."""
    return EEVEE_MAX_ABS if str(engine).lower() == "eevee" else CYCLES_MAX_ABS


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
    # the combined image and each AOV are judged side by side (numpy releases the GIL in its
    # loops); each layer's numbers are those one thread gives
    with _layers_pool() as pool:
        for render, aovs, evaluation in bands:
            _check_shapes(render, evaluation)
            kernels = compiled(evaluation)
            coverage = np.asarray(evaluation.coverage, dtype=bool)
            reference = np.asarray(evaluation.image, dtype=np.float64)
            images = {}
            for name, arr in (aovs or {}).items():
                ref = getattr(evaluation, name, None)
                if ref is None:
                    continue
                arr = np.asarray(arr)
                if arr.shape != reference.shape:
                    raise CompareError(f"the render's {name} AOV is {arr.shape[1]}x"
                                       f"{arr.shape[0]}, the scene renders {reference.shape[1]}x"
                                       f"{reference.shape[0]}")
                images[name] = (arr, np.asarray(ref, np.float64))
            # ranges are asked for where the combined image fails only: the AOVs are
            # diagnostics (black under OSL), and a range found there would cost nine
            # evaluations of the formula per pixel
            cand, j = _with_float32_ranges(evaluation, render, reference, tol, kernels)
            if j is None:
                j = judge(render, reference, *_candidate_values(cand, "image"),
                          kernels=kernels)
            if on_band is not None:
                on_band(render, evaluation, j)

            def aov(item, coverage=coverage, evaluation=evaluation, cand=cand,
                    kernels=kernels):
                name, (arr, ref) = item
                if kernels is not None:
                    any_written, any_needed = kernels.written_and_needed(arr, ref, coverage,
                                                                         float(tol))
                else:
                    any_written = bool(np.any(arr))
                    any_needed = bool(np.any(np.abs(ref[coverage]) > tol))
                return (bool(any_written), bool(any_needed),
                        _partial(arr, ref, coverage, tol, evaluation, name, cand,
                                 kernels=kernels, arrays=keep))

            jobs = [pool.submit(aov, item) for item in images.items()]
            shares = {"image": _partial(render, reference, coverage, tol, evaluation, "image",
                                        cand, j, kernels=kernels, arrays=keep)}
            for name, job in zip(images, jobs):
                any_written, any_needed, shares[name] = job.result()
                written[name] = written.get(name, False) or any_written
                needed[name] = needed.get(name, False) or any_needed
            for name, share in shares.items():
                if not keep:
                    share["arrays"] = None     # the band's per-pixel errors go with the band
                parts.setdefault(name, []).append(share)
    if evaluation is None:
        raise CompareError("nothing to compare: no rows")
    metrics = _combine(parts.pop("image"), tol, evaluation, keep)
    for name, p in parts.items():
        if not written[name] and needed[name]:
            metrics.unwritten_aovs.append(name)
        else:
            metrics.aovs[name] = _combine(p, tol, evaluation, keep)
    return metrics


def _layers_pool():
    """Threads judging the AOVs beside the combined image: one fewer than the evaluator's."""
    from concurrent.futures import ThreadPoolExecutor

    from .raster import threads
    return ThreadPoolExecutor(max_workers=max(1, threads() - 1), thread_name_prefix="phong-aov")
