"""The sRGB transfer curve (IEC 61966-2-1), both ways: display values of the PNGs the
evaluator writes and of the 8/16-bit images it reads. Importable from :mod:`imageio` too."""

from __future__ import annotations

import functools

import numpy as np


def srgb_encode(linear):
    """Linear → sRGB display values (IEC 61966-2-1), clipped to [0, 1]; NaN → 0. Same shape."""
    x = np.clip(np.nan_to_num(np.asarray(linear, dtype=np.float64), nan=0.0), 0.0, 1.0)
    if x.ndim == 0:
        return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    # the power only where it is taken (a render's background is black): the same values
    out = 12.92 * x
    bright = x > 0.0031308
    out[bright] = 1.055 * np.power(x[bright], 1 / 2.4) - 0.055
    return out


def display_bytes(image, encode=True):
    """Float linear values → the uint8 display values of an 8-bit PNG: sRGB-encoded when
    ``encode`` (else taken as display values), clipped to [0, 1], NaN → 0, rounded (half to
    even). Same shape. The definition; ``_verdict_kernels.display_bytes`` gives the same bytes
    through :func:`display_thresholds`."""
    arr = np.asarray(image)
    if encode:
        arr = srgb_encode(arr)
    return np.round(np.clip(np.nan_to_num(arr, nan=0.0), 0.0, 1.0) * 255).astype(np.uint8)


@functools.lru_cache(maxsize=2)
def display_thresholds(encode=True):
    """(255,) float64, increasing: entry k − 1 is the smallest float64 that
    :func:`display_bytes` makes k or more, so a value's byte is the count of entries ≤ it
    (NaN: 0). Found by bisection over the float64s in [0, 1] with :func:`display_bytes`
    itself, the same byte for every value as long as it never decreases with its input
    (``tests/test_verdict_kernels.py`` checks every float64 around each entry)."""
    k = np.arange(1, 256)
    lo = np.zeros(255, np.int64)                         # the bits of 0.0: byte 0
    hi = np.full(255, np.float64(1.0).view(np.int64))    # the bits of 1.0: byte 255
    while np.any(hi - lo > 1):
        mid = lo + (hi - lo) // 2
        at_least = display_bytes(mid.view(np.float64), encode) >= k
        hi, lo = np.where(at_least, mid, hi), np.where(at_least, lo, mid)
    return hi.view(np.float64)


def srgb_decode(encoded):
    """sRGB display values in [0, 1] → linear (IEC 61966-2-1). Same shape and dtype."""
    x = np.asarray(encoded)
    lin = np.where(x <= 0.04045, x / 12.92, np.power((x + 0.055) / 1.055, 2.4))
    return lin.astype(x.dtype, copy=False)
