"""The perceptual FLIP error of a submission against the reference: the figure a person sees
when the two are alternated on a screen, shown beside the exact verdict, never deciding it.

FLIP (NVIDIA's LDR-FLIP, the optional ``flip-evaluator`` package: the ``report`` extra) is
computed on the two sRGB display images (the 8-bit pictures a viewer shows) at
:data:`PIXELS_PER_DEGREE`: a 0.7 m wide 3840-pixel monitor seen from 0.7 m, the package's own
default. 0 means identical pictures, 1 the largest difference.
"""

from __future__ import annotations

import numpy as np

#: Pixels per degree of visual angle the FLIP figure assumes (flip-evaluator's default: 3840
#: pixels over 0.7 m, seen from 0.7 m).
PIXELS_PER_DEGREE = 67.0

#: FLIP's filters reach this far (pixels) at :data:`PIXELS_PER_DEGREE`: the spatial filter
#: 3σ = 3·sqrt(0.04/(2π²))·ppd ≈ 9 px, the feature filter 3·0.5·0.082·ppd ≈ 8 px; the crop
#: below keeps twice that around every differing pixel.
FILTER_REACH = 24


def available():
    """None when FLIP can be computed, else the one line saying why not."""
    try:
        import flip_evaluator  # noqa: F401
    except ImportError:
        return ("FLIP not computed: the flip-evaluator package is not installed "
                "(pip install 'blender_phong[report]')")
    return None


def mean_flip(reference, test):
    """Mean LDR-FLIP of ``test`` against ``reference``, both (H, W, 3) uint8 sRGB display
    images. Where the two are equal the error map is 0 beyond the filters' reach, so only the
    box around the differing pixels (grown by :data:`FILTER_REACH`, clipped to the image) is
    evaluated, and its error summed over the whole image's pixel count."""
    import flip_evaluator as flip

    ref, got = np.asarray(reference), np.asarray(test)
    if ref.dtype != np.uint8 or got.dtype != np.uint8 or ref.shape != got.shape:
        raise ValueError(f"mean_flip: expected two uint8 images of one shape, got "
                         f"{ref.dtype} {ref.shape} and {got.dtype} {got.shape}")
    differ = np.argwhere((ref != got).any(axis=2))
    if not len(differ):
        return 0.0
    h, w = ref.shape[:2]
    (y0, x0), (y1, x1) = differ.min(axis=0), differ.max(axis=0)
    y0, x0 = max(0, y0 - FILTER_REACH), max(0, x0 - FILTER_REACH)
    y1, x1 = min(h, y1 + FILTER_REACH + 1), min(w, x1 + FILTER_REACH + 1)
    crop = (slice(y0, y1), slice(x0, x1))
    errors, _, _ = flip.evaluate((ref[crop] / np.float32(255)).astype(np.float32),
                                 (got[crop] / np.float32(255)).astype(np.float32), "LDR",
                                 applyMagma=False, computeMeanError=False,
                                 parameters={"ppd": PIXELS_PER_DEGREE})
    return float(np.asarray(errors, np.float64).sum() / (h * w))
