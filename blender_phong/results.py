"""What an evaluation returns: the image with its terms, ids and masks (:class:`Evaluation`),
and every other colour a correct renderer may produce at a pixel (:class:`Candidates`: edge
bands, silhouettes, terminator ties, float32 ranges, filter envelopes; docs/verdict.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import backend as backends
from . import raster, shading
from .candidate_kinds import CandidateKind

#: Candidate kinds (``Candidates.kind``), one home: ``candidate_kinds.CandidateKind``.
BAND, BEHIND, DEPTH = CandidateKind.BAND, CandidateKind.BEHIND, CandidateKind.DEPTH
TIE, RANGE, ENVELOPE = CandidateKind.TIE, CandidateKind.RANGE, CandidateKind.ENVELOPE
KIND_NAMES: dict[int, str] = {int(kind): kind.label for kind in CandidateKind}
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
    ambiguous : the terminator ties alone (see :func:`hit_vectors.terminator_ties`), for reports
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
    ambiguous: np.ndarray | None = None
    candidates: Candidates = field(default_factory=Candidates.empty)
    object_names: tuple = ()
    offsets: np.ndarray | None = None
    timings: dict = field(default_factory=dict)
    evaluations: dict = field(default_factory=dict)
    context: tuple | None = field(default=None, repr=False, compare=False)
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
        found = candidate_rows(pix + base, got.terms, tri, RANGE)
        add_range(scene, geom, lights, found, position, (0.5, 0.5), self.backend)
        found.pixel = found.pixel - base
        return found


def candidate_rows(pixel, terms, triangle, kind):
    """Candidates from shaded terms (image = their sum)."""
    return Candidates(pixel, terms.ambient + terms.diffuse + terms.specular, terms.ambient,
                      terms.diffuse, terms.specular, np.asarray(triangle, np.int64),
                      np.broadcast_to(np.asarray(kind, np.int8), (len(pixel),)).copy())


#: Directions of the octagon around a pixel centre whose corners bound a hit's float32 range:
#: circumscribed about the disc (radius / cos 22.5°), so a colour linear across it takes its
#: extremes over the disc at those corners or beyond.
_OCTAGON = np.array([(math.cos(a), math.sin(a)) for a in np.arange(8) * math.pi / 4]) \
    / math.cos(math.pi / 8)


def add_range(scene, geom, lights, rows, position, offset, backend):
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

