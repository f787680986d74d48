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
"""

from __future__ import annotations

import copy
import math
import threading
import time
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace

import numpy as np

from . import backend as backends
from . import lighting, limits, raster, shading, transform
from .candidate_kinds import CandidateKind
from .raster import threads


class ResolutionTooLarge(MemoryError):
    """The evaluation would need more than ``limits.MEMORY_CAP``; the message says how much."""


#: Candidate kinds (``Candidates.kind``), one home: ``candidate_kinds.CandidateKind``.
BAND, BEHIND, DEPTH = CandidateKind.BAND, CandidateKind.BEHIND, CandidateKind.DEPTH
TIE, RANGE, ENVELOPE = CandidateKind.TIE, CandidateKind.RANGE, CandidateKind.ENVELOPE
KIND_NAMES = {kind: kind.label for kind in CandidateKind}
TERM_NAMES = ("image", "ambient", "diffuse", "specular")


@dataclass
class Candidates:
    """Colours other than the nearest hit's that a correct renderer may produce at a pixel
    (``docs/verdict.md``), one row per (pixel, candidate); a pixel may have several rows.

    pixel : (k,) int64, flat image index (row-major, top row first)
    image, ambient, diffuse, specular : (k, 3) float64, the candidate's colour and terms
    triangle : (k,) int64, global triangle id, −1 for the background
    kind : (k,) int8: BAND (a triangle whose edge band holds the pixel centre), BEHIND (what a
        ray moved within the band reaches past an open edge: the nearest robust hit or the
        background), DEPTH (a hit within float32 depth noise of the nearest), TIE (the lit/unlit
        variant of a hit at a float32 terminator tie), RANGE (a hit's colour over the float32
        uncertainty of its position: see ``low``), ENVELOPE (an anti-aliased pixel's range)
    low, high : name → (k, 3), per term a range instead of a value (RANGE, ENVELOPE rows);
        rows (or names) without one are points
    """

    pixel: np.ndarray
    image: np.ndarray
    ambient: np.ndarray
    diffuse: np.ndarray
    specular: np.ndarray
    triangle: np.ndarray
    kind: np.ndarray
    low: dict = field(default_factory=dict)
    high: dict = field(default_factory=dict)

    def __len__(self):
        return len(self.pixel)

    def bounds(self, name):
        """(low, high), each (k, 3), of term ``name`` ("image" for the colour)."""
        value = getattr(self, name)
        return self.low.get(name, value), self.high.get(name, value)

    @classmethod
    def empty(cls):
        return cls(np.zeros(0, np.int64), *(np.zeros((0, 3)) for _ in range(4)),
                   np.zeros(0, np.int64), np.zeros(0, np.int8))

    @classmethod
    def concat(cls, parts):
        parts = [p for p in parts if len(p)]
        if not parts:
            return cls.empty()
        out = cls(*(np.concatenate([getattr(p, f) for p in parts])
                    for f in ("pixel",) + TERM_NAMES + ("triangle", "kind")))
        if any(p.low for p in parts):
            for name in TERM_NAMES:
                out.low[name] = np.concatenate([p.bounds(name)[0] for p in parts])
                out.high[name] = np.concatenate([p.bounds(name)[1] for p in parts])
        return out


@dataclass
class Evaluation:
    """Result of :func:`evaluate`; images are (H, W, ...) top row first, linear RGB float64.

    image : background where nothing is hit
    ambient, diffuse, specular : the three terms (zero where nothing is hit); image = their sum
        on covered pixels
    coverage : object pixels (any sample hit)
    edge : pixels with more than one candidate colour (``candidates``): a pixel centre in the
        edge band of a visible triangle, on a silhouette, or at a float32 terminator tie
    ambiguous : the terminator ties alone (see :func:`shading.terminator_ties`), for reports
    candidates : :class:`Candidates`, the other colours a correct render may show
    triangle, object : ids of the hit at the (centre) sample, −1 for none
    object_names : the scene's object names; offsets : (objects + 1,) int64, object o owns
        global triangles offsets[o] : offsets[o + 1] (for "triangle 412 of 'Torus'")
    timings : seconds per stage
    evaluations : lighting evaluations by kind: triangles (flat), corners (gouraud), pixels
        (phong), and "candidates" (colours computed for the other candidates)
    """

    image: np.ndarray
    ambient: np.ndarray
    diffuse: np.ndarray
    specular: np.ndarray
    coverage: np.ndarray
    edge: np.ndarray
    triangle: np.ndarray
    object: np.ndarray
    ambiguous: np.ndarray = None
    candidates: Candidates = field(default_factory=Candidates.empty)
    object_names: tuple = ()
    offsets: np.ndarray = None
    timings: dict = field(default_factory=dict)
    evaluations: dict = field(default_factory=dict)
    context: tuple = field(default=None, repr=False, compare=False)
    row0: int = 0
    backend: backends.Backend = field(default=backends.NUMPY, repr=False, compare=False)

    @property
    def evaluator(self):
        """One line for reports: which backend evaluated, and why (``backend.choose``)."""
        return self.backend.description

    def float32_ranges(self, pixels):
        """RANGE candidates at flat image ``pixels``: every triangle candidate there (the
        nearest hit and the BAND/BEHIND/DEPTH rows) as its colour over the disc of its float32
        hit uncertainty around the pixel centre (``raster.float32_pixels``).

        A renderer intersects float32 triangles: its hit may lie anywhere within that disc, a
        shift that only matters where a colour changes fast (a grazing triangle at a
        silhouette, far from the origin). The comparison asks for these only at pixels no
        point candidate matches; None when the evaluation cannot (anti-aliased, or made
        without a scene).
        """
        if self.context is None:
            return None
        scene, geom, lights = self.context
        pixels = np.asarray(pixels, np.int64)
        tri_img = np.asarray(self.triangle).reshape(-1)
        own = pixels[tri_img[pixels] >= 0]
        cand = self.candidates
        at = np.isin(cand.pixel, pixels) & (cand.triangle >= 0) & \
            np.isin(cand.kind, (BAND, BEHIND, DEPTH))
        pix = np.concatenate([own, cand.pixel[at]])
        tri = np.concatenate([tri_img[own], cand.triangle[at]])
        if not len(pix):
            return Candidates.empty()
        base = self.row0 * np.asarray(self.triangle).shape[1]   # the image's flat indices
        bary, position = raster.hits_at(scene.camera, geom.soup, tri, pix + base, (0.5, 0.5))
        got = shading.shade_hits(scene, geom, tri, bary, position, lights, variants=False,
                                 backend=self.backend)
        rows = _rows(pix + base, got.terms, tri, RANGE)
        _add_range(scene, geom, lights, rows, position, (0.5, 0.5), self.backend)
        rows.pixel = rows.pixel - base
        return rows


def sample_offsets(aa_samples):
    """The s × s grid of sample offsets inside a pixel, s = √aa_samples, as (ox, oy) pairs.
    The sample whose ids are reported comes first: the centre for odd s, the one just up and
    right of it for even s."""
    s = math.isqrt(aa_samples)
    grid = [((k + 0.5) / s, (l + 0.5) / s) for l in range(s) for k in range(s)]
    first = (s // 2) * s + s // 2
    return [grid[first]] + grid[:first] + grid[first + 1:]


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


def _in_order(work, items, workers):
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


def _pass_strips(scene, geom, lights, offset, progress=None, workers=None, backend=None):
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

    yield from _in_order(strip, rows, workers)


def _sample_pass(scene, geom, lights, offset, progress=None, workers=None, backend=None):
    """One sample pass as whole-image arrays (:class:`_Pass`): :func:`_pass_strips` put
    together (the anti-aliased evaluation's windows need the whole pass)."""
    w, h = transform.image_size(scene.camera)
    terms = lighting.Terms(*(np.zeros((h * w, 3)) for _ in range(3)))
    total = np.zeros((h * w, 3))
    triangle = np.full((h, w), -1, dtype=np.int64)
    obj = np.full((h, w), -1, dtype=np.int64)
    ties = np.zeros(h * w, dtype=bool)
    counts = {"triangles": 0, "corners": 0, "pixels": 0}
    parts, t_raster, t_shading = [], 0.0, 0.0
    stream = _pass_strips(scene, geom, lights, offset, progress, workers, backend)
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
    parts = [_rows(at[got.variant_of], got.variants, tri[got.variant_of], TIE)]
    extra = rast.extra
    hit = np.flatnonzero(extra.triangle >= 0)
    if len(hit):
        other = shading.shade_hits(scene, geom, extra.triangle[hit], extra.barycentric[hit],
                                   extra.position[hit], lights, backend=backend)
        parts.append(_rows(extra.pixel[hit], other.terms, extra.triangle[hit],
                           extra.kind[hit]))
        v = other.variant_of
        parts.append(_rows(extra.pixel[hit][v], other.variants, extra.triangle[hit][v], TIE))
    miss = np.flatnonzero(extra.triangle < 0)
    if len(miss):
        zero = np.zeros((len(miss), 3))
        parts.append(Candidates(extra.pixel[miss], np.broadcast_to(
            scene.render.background, (len(miss), 3)).copy(), zero, zero.copy(), zero.copy(),
            np.full(len(miss), -1, np.int64), np.full(len(miss), BEHIND, np.int8)))
    return terms, total, ties, parts, got.counts


def _rows(pixel, terms, triangle, kind):
    """Candidates from shaded terms (image = their sum)."""
    return Candidates(pixel, terms.ambient + terms.diffuse + terms.specular, terms.ambient,
                      terms.diffuse, terms.specular, np.asarray(triangle, np.int64),
                      np.broadcast_to(np.asarray(kind, np.int8), (len(pixel),)).copy())


#: Directions of the octagon around a pixel centre whose corners bound a hit's float32 range:
#: circumscribed about the disc (radius / cos 22.5°), so a colour linear across it takes its
#: extremes over the disc at those corners or beyond.
_OCTAGON = np.array([(math.cos(a), math.sin(a)) for a in np.arange(8) * math.pi / 4]) \
    / math.cos(math.pi / 8)


def _add_range(scene, geom, lights, rows, position, offset, backend):
    """Give ``rows`` (Candidates of triangles) the range of their colour over the disc of
    their hit's float32 uncertainty (in place)."""
    radius = raster.float32_pixels(scene.camera, geom.soup, rows.triangle, position)
    wide = np.flatnonzero(radius > 0)
    if not len(wide):
        return
    low = {name: getattr(rows, name).copy() for name in TERM_NAMES}
    high = {name: getattr(rows, name).copy() for name in TERM_NAMES}
    tri, pixel, r = rows.triangle[wide], rows.pixel[wide], radius[wide]
    for dx, dy in _OCTAGON:
        at = (offset[0] + r * dx, offset[1] + r * dy)
        b, p = raster.hits_at(scene.camera, geom.soup, tri, pixel, at)
        t = shading.shade_hits(scene, geom, tri, b, p, lights, variants=False,
                               backend=backend).terms
        for name, value in zip(TERM_NAMES, (t.total, t.ambient, t.diffuse, t.specular)):
            low[name][wide] = np.minimum(low[name][wide], value)
            high[name][wide] = np.maximum(high[name][wide], value)
    rows.low.update(low)
    rows.high.update(high)


#: Half-width (pixels) of the square that holds every sample a renderer's pixel filter can
#: give a pixel when it anti-aliases (the add-on's study settings: a 1.5 px filter on both
#: engines, render_settings.AA_FILTER_WIDTH): Cycles importance-samples its Gaussian over
#: ±1.5 × width (its film.cpp triples a Gaussian's width and halves it), EEVEE weights the
#: samples within filter_size of the centre, the evaluator's own box filter its pixel.
AA_FOOTPRINT = {"cycles": 2.25, "eevee": 1.5, "evaluator": 0.5}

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
    parts = []
    one = None
    for band in bands(scene, progress, checked=True, backend=backend):
        if band.row0 == 0 and len(band.image) == h:   # one band: the image itself
            one = band
            continue
        if one is None:
            one = _empty_evaluation(scene, h, w, band)
        r0, r1 = band.row0, band.row0 + len(band.image)
        for name in ("image", "ambient", "diffuse", "specular", "coverage", "edge",
                     "triangle", "object", "ambiguous"):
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


def _empty_evaluation(scene, h, w, band):
    """An :class:`Evaluation` of ``h`` × ``w`` pixels for :func:`evaluate` to fill band by
    band (its names, offsets and context from ``band``)."""
    return Evaluation(image=np.zeros((h, w, 3)), ambient=np.zeros((h, w, 3)),
                      diffuse=np.zeros((h, w, 3)), specular=np.zeros((h, w, 3)),
                      coverage=np.zeros((h, w), bool), edge=np.zeros((h, w), bool),
                      triangle=np.full((h, w), -1, np.int64),
                      object=np.full((h, w), -1, np.int64), ambiguous=np.zeros((h, w), bool),
                      object_names=band.object_names, offsets=band.offsets,
                      timings={}, evaluations={}, context=band.context, backend=band.backend)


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
    geom = shading.prepare(scene)
    lights = lighting.pack_lights(scene.lights)
    timings["prepare"] = time.perf_counter() - t_start
    if scene.render.aa_samples > 1:
        yield _supersampled(scene, geom, lights, timings, t_start, progress, backend)
        return

    def strip_progress(done, total):
        if progress is not None and total:
            progress(int(100 * done / total), 100)

    stream = _pass_strips(scene, geom, lights, (0.5, 0.5), strip_progress, backend=backend)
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


def window_camera(camera, x0, y0, width, height):
    """The camera whose image is the ``width`` × ``height`` pixels of ``camera``'s image from
    pixel (x0, y0) (counted from the bottom-left; may reach beyond the frame), with the same
    pixels (size, place, aspect): its pixel (x, y) is pixel (x0 + x, y0 + y) of ``camera``.
    The view plane (``transform.viewplane``) keeps its pixel size and moves its centre by the
    window's offset, through the fitted sensor and the shift."""
    w, h = transform.image_size(camera)
    aspx, aspy = camera.pixel_aspect_x, camera.pixel_aspect_y
    fit, sensor = camera.sensor_fit, camera.sensor_width
    if fit == "AUTO":
        fit = "HORIZONTAL" if aspx * w >= aspy * h else "VERTICAL"
    elif fit == "VERTICAL":
        sensor = camera.sensor_height
    ycor = aspy / aspx
    viewfac = w if fit == "HORIZONTAL" else ycor * h
    window = width if fit == "HORIZONTAL" else ycor * height
    scale = window / viewfac
    dx = camera.shift_x * viewfac + x0 + 0.5 * (width - w)
    dy = camera.shift_y * viewfac + ycor * (y0 + 0.5 * (height - h))
    return replace(camera, resolution_x=width, resolution_y=height, resolution_percentage=100,
                   sensor_fit=fit, sensor_width=sensor * scale, sensor_height=sensor * scale,
                   ortho_scale=camera.ortho_scale * scale, shift_x=dx / window,
                   shift_y=dy / window, border=None, crop_to_border=False)


def expanded_camera(camera, margin):
    """The camera with ``margin`` more pixels on every side of its image and the same pixels
    (size, place, aspect): image pixel (x, y) of ``camera`` is pixel (x + margin, y + margin)
    of the result. For the samples a pixel filter takes beyond the frame."""
    w, h = transform.image_size(camera)
    return window_camera(camera, -margin, -margin, w + 2 * margin, h + 2 * margin)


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


def _supersampled(scene, geom, lights, timings, t_start, progress, backend):
    """:func:`evaluate` with N > 1 samples per pixel: the grid mean and the filter envelope."""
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
        one = _sample_pass(wide, geom, lights, offset, strip_progress, backend=backend)
        timings["raster"] += one.raster_seconds
        for k, v in one.counts.items():
            counts[k] += v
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
