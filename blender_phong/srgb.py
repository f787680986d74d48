"""The sRGB transfer curve (IEC 61966-2-1), both ways: display values of the PNGs the
evaluator writes and of the 8/16-bit images it reads. Importable from :mod:`imageio` too."""

from __future__ import annotations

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


def srgb_decode(encoded):
    """sRGB display values in [0, 1] → linear (IEC 61966-2-1). Same shape and dtype."""
    x = np.asarray(encoded)
    lin = np.where(x <= 0.04045, x / 12.92, np.power((x + 0.055) / 1.055, 2.4))
    return lin.astype(x.dtype, copy=False)
