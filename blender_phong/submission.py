"""A student's image as stored, and the evaluator's image seen in the same space.

Float files (EXR, PFM) hold linear values; integer files (PNG, PPM/PNM, 8 or 16 bits) hold
display values in the declared encoding (sRGB by default). :class:`DisplayEvaluation` encodes
the evaluation (image, candidates, float32 ranges) the same way, so ``compare.compare`` judges
an integer image in display space (docs/grading.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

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


def evaluation_of(handout):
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
