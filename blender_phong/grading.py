"""Grade a student's image of a handout: the verdict Verify gives, in the space the file is in.

``grade_image(handout, image)`` reads any common image (EXR, PFM, PNG 8/16-bit, PPM/PNM; RGB
or RGBA, alpha ignored), judges every pixel against its candidates with ``compare.compare``
(the one verdict: ``docs/verdict.md``) and, on FAIL, asks the diagnosis which named mistake the
image shows (:mod:`blender_phong.diagnosis`).

Spaces: a float file holds linear values and is judged in linear RGB to
``tolerances.GRADE_FLOAT_MAX_ABS``; an integer file holds display values (the declared
encoding, sRGB by default) and is judged in display space, the evaluator's values encoded the
same way, to ``tolerances.display_tolerance`` (½ step plus the float tolerance through the
encoding's slope). ``docs/grading.md`` says why and what that catches.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .handout import Handout
from .tolerances import GRADE_FLOAT_MAX_ABS, display_tolerance

ENCODINGS = ("srgb", "linear")


@dataclass
class Submission:
    """A student's image as stored: (H, W, 3) float32 top row first; display values in [0, 1]
    for an integer file (``levels`` > 0), linear values for a float file (``levels`` 0)."""

    path: Path
    rgb: np.ndarray
    levels: int
    encoding: str
    format: str

    @property
    def space(self):
        if not self.levels:
            return "linear-float"
        bits = 8 if self.levels == 255 else 16
        return f"{self.encoding}-{bits}bit"

    @property
    def tolerance(self):
        return GRADE_FLOAT_MAX_ABS if not self.levels else display_tolerance(self.levels,
                                                                             self.encoding)


def read_submission(path, encoding=None):
    """Read a student's image → :class:`Submission`. ``encoding`` ("srgb" or "linear") is what
    an integer file holds (default sRGB); a float file is linear (asking "srgb" of one is an
    error). PFM rows are stored bottom row first (its specification) and OpenImageIO hands them
    over in file order, so they are flipped here. Raises ``imageio.ImageError``."""
    from . import imageio

    path = Path(path)
    if encoding is not None and encoding not in ENCODINGS:
        raise imageio.ImageError(f"--encoding {encoding!r}: expected srgb or linear")
    oiio = imageio._oiio()
    if not path.is_file():
        raise imageio.ImageError(f"{path}: no such image file")
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise imageio.ImageError(f"{path}: cannot read as an image "
                                 f"({imageio._clean(imageio._error(oiio)) or 'unknown format'})")
    try:
        imageio._check_header(inp, path)
        spec = inp.spec()
        fmt = inp.format_name()
        base = spec.format.basetype
        pixels = inp.read_image(0, 0, 0, spec.nchannels, oiio.FLOAT)
        err = imageio._error(inp)
        if pixels is None or err:
            raise imageio.ImageError(f"{path}: the image data is truncated or corrupt "
                                     f"({imageio._clean(err) or 'read failed'})")
    finally:
        inp.close()
        imageio._error(oiio)
    arr = np.asarray(pixels, dtype=np.float32).reshape(spec.height, spec.width, spec.nchannels)
    names = [c.upper() for c in spec.channelnames]
    if all(c in names for c in "RGB"):
        arr = arr[..., [names.index(c) for c in "RGB"]]
    elif spec.nchannels in (1, 2):  # grey (and alpha)
        arr = np.repeat(arr[..., :1], 3, axis=2)
    elif spec.nchannels >= 3:
        arr = arr[..., :3]
    else:
        raise imageio.ImageError(f"{path}: expected RGB channels, got {', '.join(names)}")
    if fmt == "pnm" and path.suffix.lower() == ".pfm":
        arr = arr[::-1]
    integer = {oiio.UINT8: 255, oiio.UINT16: 65535}
    if base in integer:
        levels, enc = integer[base], encoding or "srgb"
    elif base in (oiio.HALF, oiio.FLOAT, oiio.DOUBLE):
        if encoding == "srgb":
            raise imageio.ImageError(f"{path}: a float image holds linear values; --encoding "
                                     f"srgb is for 8/16-bit files")
        levels, enc = 0, "linear"
    else:
        raise imageio.ImageError(f"{path}: {spec.format} pixels: expected 8/16-bit integers "
                                 f"or float")
    return Submission(path, np.ascontiguousarray(arr), levels, enc, fmt)


def encoder(space):
    """The map from linear values to the values a file in ``space`` holds: identity for
    linear-float, sRGB-encode-and-clip for sRGB, clip for linear integers."""
    from .imageio import srgb_encode

    if space == "linear-float":
        return lambda x: np.asarray(x, dtype=np.float64)
    if space.startswith("srgb"):
        return srgb_encode
    return lambda x: np.clip(np.nan_to_num(np.asarray(x, np.float64), nan=0.0), 0.0, 1.0)


class DisplayEvaluation:
    """An :class:`evaluate.Evaluation` seen through ``encode``: its image, candidates and
    float32 ranges encoded (a monotone map, so a range stays a range); everything else (masks,
    ids) its own. What ``compare.compare`` judges an integer image against."""

    def __init__(self, evaluation, encode):
        self._ev = evaluation
        self._encode = encode
        self.image = encode(evaluation.image)
        self.candidates = _encoded(evaluation.candidates, encode)

    def __getattr__(self, name):
        return getattr(self._ev, name)

    def float32_ranges(self, pixels):
        rows = self._ev.float32_ranges(pixels)
        return None if rows is None else _encoded(rows, self._encode)


def _encoded(cand, encode):
    from .evaluate import Candidates

    if cand is None or not len(cand):
        return cand
    out = Candidates(cand.pixel, encode(cand.image), cand.ambient, cand.diffuse, cand.specular,
                     cand.triangle, cand.kind)
    if cand.low:
        out.low = dict(cand.low, image=encode(cand.low["image"]))
        out.high = dict(cand.high, image=encode(cand.high["image"]))
    return out


@dataclass
class Diagnosis:
    """What a failing image matches instead (:func:`diagnosis.diagnose`).

    name : the mistake's id (``diagnosis.CATALOGUE``; "flipped+blinn" for a combination)
    title : its words; matches : every pixel within tolerance of the mistake's image
    share : share of the object pixels within tolerance of it (0..1); line : one sentence
    also : other mistakes that match as well (the same image)
    """

    name: str
    title: str
    matches: bool
    share: float
    line: str
    also: tuple = ()

    def to_dict(self):
        return {"name": self.name, "title": self.title, "matches": self.matches,
                "share": self.share, "line": self.line, "also": list(self.also)}


@dataclass
class Grade:
    """The grade of one image. Arrays are (H, W[, 3]) float32 top row first, in ``space``.

    verdict : "PASS" or "FAIL"; summary : the one line (as Verify's)
    max_abs : largest object-pixel error to its best candidate; within_share : share of the
        object pixels within tolerance; object_pixels : how many
    expected_display, got_display : the evaluator's image and the student's, in ``space``
    error : each pixel's error to its best candidate (inf where not finite); failing : beyond
        tolerance (or not finite)
    space : "linear-float", "srgb-8bit", "linear-8bit", "srgb-16bit", "linear-16bit"
    tolerance : the tolerance of that space; metrics : the compare.Metrics
    """

    verdict: str
    summary: str
    max_abs: float
    within_share: float
    object_pixels: int
    diagnosis: Diagnosis | None
    expected_display: np.ndarray
    got_display: np.ndarray
    error: np.ndarray
    failing: np.ndarray
    space: str
    tolerance: float = 0.0
    image_path: Path | None = None
    metrics: object = field(default=None, repr=False)

    @property
    def passed(self):
        return self.verdict == "PASS"

    def to_dict(self):
        """JSON-ready summary (no arrays)."""
        m = self.metrics
        return {"image": None if self.image_path is None else str(self.image_path),
                "verdict": self.verdict, "passed": self.passed, "summary": self.summary,
                "space": self.space, "tolerance": self.tolerance, "max_abs": self.max_abs,
                "within_share": self.within_share, "object_pixels": self.object_pixels,
                "failing_pixels": int(self.failing.sum()),
                "worst": None if m is None or m.worst is None
                else {"x": m.worst[0], "y": m.worst[1]},
                "diagnosis": None if self.diagnosis is None else self.diagnosis.to_dict()}


def evaluation_of(handout: Handout):
    """The handout's evaluation, computed once per handout (a class shares it)."""
    ev = handout.cache.get("evaluation")
    if ev is None:
        from .evaluate import evaluate

        ev = handout.cache["evaluation"] = evaluate(handout.scene)
    return ev


def check_size(handout, sub):
    from .compare import CompareError

    h, w = sub.rgb.shape[:2]
    if (w, h) != (handout.width, handout.height):
        raise CompareError(f"{sub.path} is {w}x{h} pixels but the handout asks for "
                           f"{handout.width}x{handout.height}")


def judge_submission(handout, sub):
    """(metrics, the evaluation as judged) of a submission: ``compare.compare`` in its space."""
    from . import compare

    ev = evaluation_of(handout)
    judged = ev if sub.space == "linear-float" else DisplayEvaluation(ev, encoder(sub.space))
    return compare.compare(sub.rgb, judged, sub.tolerance), judged


def grade_image(handout: Handout, image_path: Path, *, encoding: str | None = None,
                diagnose: bool = True) -> Grade:
    """Grade the image at ``image_path`` against ``handout`` (see the module docstring).
    ``encoding``: what an 8/16-bit file holds, "srgb" (default) or "linear". Raises
    ``imageio.ImageError`` / ``compare.CompareError`` for an unreadable or mis-sized file."""
    sub = read_submission(image_path, encoding)
    check_size(handout, sub)
    return grade_submission(handout, sub, diagnose=diagnose)


def grade_submission(handout, sub, *, diagnose=True):
    """:func:`grade_image` of an image already read."""
    metrics, judged = judge_submission(handout, sub)
    j = metrics._judgement  # the final one, float32 ranges included
    error = np.where(np.isfinite(j.best), j.best, np.inf).astype(np.float32)
    failing = ~(error <= sub.tolerance)
    passed = metrics.passed()
    diag = None
    if not passed and diagnose:
        from .diagnosis import diagnose as run

        diag = run(handout, sub)
    return Grade(verdict="PASS" if passed else "FAIL", summary=metrics.summary(),
                 max_abs=float(metrics.max_abs), within_share=float(metrics.share_within),
                 object_pixels=int(metrics.object_pixels), diagnosis=diag,
                 expected_display=np.asarray(judged.image, np.float32),
                 got_display=np.asarray(sub.rgb, np.float32), error=error, failing=failing,
                 space=sub.space, tolerance=float(sub.tolerance), image_path=sub.path,
                 metrics=metrics)
