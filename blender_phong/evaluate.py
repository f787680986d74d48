"""Whole-image evaluation: what the lecture's formula says every pixel of a study render is.

``evaluate(scene)`` rasterises the scene's pixel centres (``raster``), shades the hits with the
material's mode (``shading``) and the Phong model (``lighting``), and returns the image with its
three terms, coverage, ids, and every other colour a correct renderer may produce at a pixel
(``Candidates``: edge bands, silhouettes, terminator ties, float32 ranges; docs/verdict.md).

Anti-aliasing: with ``scene.render.aa_samples = N > 1`` (N a square, s = √N) every pixel is
sampled on the regular s × s grid at offsets ((k + 0.5)/s, (l + 0.5)/s), k, l = 0 … s−1, from its
bottom-left corner, one full-image pass per offset; the image is their mean (a box filter).
Cycles' and EEVEE's sample positions and pixel filters differ, so the verdict judges an
anti-aliased pixel against its filter envelope (see :func:`evaluate`), not against the mean.

The pieces: ``results`` (:class:`Evaluation`, :class:`Candidates`), ``passes`` (one sample pass,
strip by strip), ``supersample`` (the anti-aliased grid and its envelopes), ``camera_windows``
(a border's crop, a filter's margin); ``backend`` (where the hot operations run, chosen once per
evaluation). Here: the memory check, the band-by-band evaluation and the render border.
"""

from __future__ import annotations

import copy
import time
from dataclasses import replace

import numpy as np

from . import backend as backends
from . import lighting, limits, shading, transform
from .camera_windows import expanded_camera, window_camera
from .passes import frame, pass_strips, set_up
from .raster import threads
from .results import (
    BAND,
    BEHIND,
    DEPTH,
    ENVELOPE,
    KIND_NAMES,
    RANGE,
    TERM_NAMES,
    TIE,
    Candidates,
    Evaluation,
)
from .supersample import AA_FOOTPRINT, sample_offsets, supersampled

#: The names callers import from here; each lives in the module of its concern.
__all__ = ["AA_FOOTPRINT", "BAND", "BEHIND", "DEPTH", "ENVELOPE", "KIND_NAMES", "RANGE",
           "TERM_NAMES", "TIE", "Candidates", "Evaluation", "ResolutionTooLarge", "bands",
           "check_memory", "evaluate", "expanded_camera", "sample_offsets", "threads",
           "window_camera"]


class ResolutionTooLarge(MemoryError):
    """The evaluation would need more than ``limits.MEMORY_CAP``; the message says how much."""


def check_memory(scene, whole=False):
    """Raise :class:`ResolutionTooLarge` before allocating anything if the evaluation (band by
    band, or with ``whole`` the whole image) would need more than ``limits.MEMORY_CAP``."""
    need = limits.estimate_bytes(scene, whole)
    if need > limits.MEMORY_CAP:
        w, h = transform.image_size(scene.camera)
        tris = sum(len(ob.triangles) for ob in scene.objects)
        raise ResolutionTooLarge(
            f"resolution {w}x{h} ({w * h / 1e6:.1f} Mpixel, {tris} triangles, "
            f"{scene.render.aa_samples} sample{'s' * (scene.render.aa_samples != 1)}) needs "
            f"about {need / 2**30:.1f} GiB to evaluate, more than the "
            f"{limits.MEMORY_CAP / 2**30:g} GiB {limits.CAP_SCOPE}: lower "
            f"camera.resolution_percentage, the resolution, the samples or the triangles")



def evaluate(scene, progress=None, backend=None):
    """Evaluate a :class:`blender_phong.scene.Scene`: the whole image at once (:func:`bands`
    put together, the same bit for bit).

    progress : optional callable(done, total), called as work completes (units are arbitrary)
    backend : where the hot operations run, chosen once for the whole evaluation
        (``backend.choose``): a ``backend.Backend``, "numpy", "numba" or "auto"; None for
        ``$PHONG_STUDY_ACCEL`` (default auto: numba for large work when it loads)
    returns : :class:`Evaluation`

    With one sample per pixel (``render.aa_samples = 1``) every pixel centre gets the nearest
    hit's colour and its other candidates. Anti-aliased (N > 1), the image is the mean of an
    √N × √N grid per pixel, and each pixel's one candidate is its *filter envelope*: per
    channel the range of every candidate colour of every grid sample within the renderer's
    filter footprint (``AA_FOOTPRINT``), widened by half a grid step of the local gradient.
    A renderer's filtered pixel is a weighted mean of its samples' colours with non-negative
    weights, so it lies inside; docs/verdict.md says what this can and cannot catch.

    Its outputs hold ~120 bytes per pixel (float64 images): a whole 100-megapixel image is
    12 GB, so :func:`check_memory` bounds it by ``limits.MEMORY_CAP``; the command line
    works band by band instead (``blender_phong.stream``).
    """
    check_memory(scene, whole=True)
    t_start = time.perf_counter()
    w, h = scene.camera.size  # the border's pixels when cropped
    out = None
    if scene.camera.border is None and scene.render.aa_samples == 1:
        out = frame(w, h)     # the strips write their rows into it: nothing to copy here
    parts = []
    one = None
    for band in _bands(scene, progress, True, backend, out):
        if out is None and band.row0 == 0 and len(band.image) == h:   # one band: the image
            one = band
            continue
        if one is None:
            one = _empty_evaluation(scene, h, w, band, out)
        r0, r1 = band.row0, band.row0 + len(band.image)
        copied = ("coverage", "edge") if out is not None else (
            "image", "ambient", "diffuse", "specular", "coverage", "edge", "triangle",
            "object", "ambiguous")
        for name in copied:
            getattr(one, name)[r0:r1] = getattr(band, name)
        c = band.candidates
        c.pixel = c.pixel + r0 * w
        parts.append(c)
        for k, v in band.timings.items():
            one.timings[k] = one.timings.get(k, 0.0) + v
        for k, v in band.evaluations.items():
            one.evaluations[k] = one.evaluations.get(k, 0) + v
    if parts:
        one.candidates = Candidates.concat(parts)
        one.row0 = 0
    one.timings["total"] = time.perf_counter() - t_start
    return one


def _empty_evaluation(scene, h, w, band, out=None):
    """An :class:`Evaluation` of ``h`` × ``w`` pixels for :func:`evaluate` to fill band by
    band (its names, offsets and context from ``band``); with ``out`` (a ``passes.Frame``
    the bands were written into) its images and ids are that frame's."""
    if out is None:
        out = frame(w, h)
    image = (h, w, 3)
    return Evaluation(image=out.total.reshape(image), ambient=out.terms.ambient.reshape(image),
                      diffuse=out.terms.diffuse.reshape(image),
                      specular=out.terms.specular.reshape(image),
                      coverage=np.zeros((h, w), bool), edge=np.zeros((h, w), bool),
                      triangle=out.triangle, object=out.object,
                      ambiguous=out.ties.reshape(h, w), object_names=band.object_names,
                      offsets=band.offsets, timings={}, evaluations={}, context=band.context,
                      backend=band.backend)


def bands(scene, progress=None, checked=False, backend=None):
    """The evaluation of ``scene`` band by band, top to bottom: an :class:`Evaluation` of image
    rows ``row0`` … ``row0 + len(image) − 1`` each, its candidates' ``pixel`` flat indices
    within the band. Memory holds a few bands (``raster.STRIP_PIXELS`` pixels each, per
    thread) and the scene's per-triangle set-up, never the image.

    Anti-aliased (``render.aa_samples`` > 1) there is one band, the whole image: its filter
    envelopes are windows over whole sample passes, so its memory grows with the pixels
    (``limits.estimate_bytes``, bounded by ``limits.MEMORY_CAP``).

    progress : optional callable(done, total); checked : the memory check is done already;
    backend : as for :func:`evaluate`, chosen once here for every band
    """
    return _bands(scene, progress, checked, backend)


def _bands(scene, progress, checked, backend, out=None):
    """:func:`bands`; with ``out`` (a ``passes.Frame`` of the whole image, one sample per
    pixel, no border) every band's images and ids are views of its rows."""
    if scene.camera.border is not None:
        yield from _bordered(scene, progress, checked, backend)
        return
    if not checked:
        check_memory(scene)
    w, h = transform.image_size(scene.camera)
    backend = backends.choose(backend, w * h * scene.render.aa_samples,
                              sum(len(ob.triangles) for ob in scene.objects))
    t_start = time.perf_counter()
    timings = {"prepare": 0.0, "raster": 0.0, "shading": 0.0}
    lights = lighting.pack_lights(scene.lights)
    if scene.render.aa_samples > 1:
        geom = shading.prepare(scene)
        timings["prepare"] = time.perf_counter() - t_start
        yield supersampled(scene, geom, lights, timings, t_start, progress, backend)
        return
    # the set-up (normals beside the view's edge functions): "prepare"
    geom, view = set_up(scene, (0.5, 0.5), backend=backend)
    timings["prepare"] = time.perf_counter() - t_start

    def strip_progress(done, total):
        if progress is not None and total:
            progress(int(100 * done / total), 100)

    stream = pass_strips(scene, geom, lights, (0.5, 0.5), strip_progress, backend=backend,
                         out=out, view=view)
    timings["raster"] += next(stream)
    names = tuple(ob.name for ob in scene.objects)
    for s in stream:
        n = s.r1 - s.r0
        shape = (n, w, 3)
        cand = s.candidates
        cand.pixel = cand.pixel - s.r0 * w
        edge = np.zeros(n * w, dtype=bool)
        edge[cand.pixel] = True
        timings["raster"] += s.raster_seconds
        timings["shading"] += s.shading_seconds
        yield Evaluation(image=s.total.reshape(shape), ambient=s.terms.ambient.reshape(shape),
                         diffuse=s.terms.diffuse.reshape(shape),
                         specular=s.terms.specular.reshape(shape),
                         coverage=s.triangle >= 0, edge=edge.reshape(n, w),
                         triangle=s.triangle, object=s.object,
                         ambiguous=s.ties.reshape(n, w), candidates=cand,
                         object_names=names, offsets=geom.soup.offsets, timings=timings,
                         evaluations=dict(s.counts, candidates=len(cand)),
                         context=(scene, geom, lights), row0=s.r0, backend=backend)
        timings = {"raster": 0.0, "shading": 0.0}
    if progress is not None:
        progress(100, 100)


def _bordered(scene, progress, checked, backend):
    """:func:`bands` of a scene rendered with a render border (``camera.border``).

    Cropped, the image is the border's pixels, evaluated through the camera of that window
    (:func:`window_camera`). Not cropped, it is the full frame with every pixel outside the
    border 0 and no other candidate: Blender renders only the border and leaves the rest
    empty (the EXR's data window is the border; ``imageio`` pads it with zeros)."""
    camera = scene.camera
    x0, y0, x1, y1 = camera.border
    inner = copy.copy(scene)
    if camera.crop_to_border:
        inner.camera = window_camera(camera, x0, y0, x1 - x0, y1 - y0)
        yield from bands(inner, progress, checked, backend)
        return
    inner.camera = replace(camera, border=None, crop_to_border=False)
    h = transform.image_size(inner.camera)[1]
    for ev in bands(inner, progress, checked, backend):
        n, w = ev.triangle.shape
        rows = np.arange(ev.row0, ev.row0 + n)
        inside = np.zeros((n, w), dtype=bool)
        # rows run down from the top, the border up
        inside[(rows >= h - y1) & (rows < h - y0), x0:x1] = True
        outside = ~inside
        for name in TERM_NAMES:
            getattr(ev, name)[outside] = 0.0
        ev.coverage = ev.coverage & inside
        ev.edge = ev.edge & inside
        if ev.ambiguous is not None:
            ev.ambiguous = ev.ambiguous & inside
        ev.triangle[outside] = -1
        ev.object[outside] = -1
        cand = ev.candidates
        keep = inside.reshape(-1)[cand.pixel]
        ev.candidates = Candidates(*(getattr(cand, f)[keep] for f in ("pixel",) + TERM_NAMES
                                     + ("triangle", "kind")),
                                   low={k: v[keep] for k, v in cand.low.items()},
                                   high={k: v[keep] for k, v in cand.high.items()})
        yield ev
