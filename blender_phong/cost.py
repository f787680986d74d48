"""What a shading mode costs, as the comparison sheets label it: the lighting evaluations of
the lecture's cost model beside a measured render time.

The cost model is ``docs/accuracy-vs-time.md``'s (its *evaluations* column comes from
:func:`lighting_evaluations`): flat lights once per triangle, Gouraud once per corner, Phong once
per covered pixel. The time beside it is measured the way that page measures it: warm renders
(the first render of a mode, which compiles shaders and builds the modifier's result, is not
timed), the median of :data:`WARM_RENDERS`. On a modern renderer that time hardly depends on the
mode (a fixed cost per render dominates), which is what the page found and what the labels then
show; the evaluations say what the lecture's "fast" and "slow" count.
"""

from __future__ import annotations

import numpy as np

#: Timed renders per mode after the untimed first one (the median is shown).
WARM_RENDERS = 3

_PER_TRIANGLE = {"flat": 1, "gouraud": 3}


def lighting_evaluations(mode, triangles, pixels, backend="nodes"):
    """Lighting evaluations of one image (int).

    mode : "flat" | "gouraud" | "phong"; triangles : triangles drawn; pixels : covered pixels.
    The node backend lights every triangle (flat) or corner (Gouraud) once in its geometry-nodes
    modifier, the lecture's counts. The OSL backend runs the formula in the pixel's shader, so it
    pays per pixel: once for flat, three times (one per corner) for Gouraud.
    """
    mode, backend = mode.lower(), backend.lower()
    if mode not in ("flat", "gouraud", "phong"):
        raise ValueError(f"mode: expected flat, gouraud or phong, got {mode!r}")
    if backend not in ("nodes", "osl"):
        raise ValueError(f"backend: expected nodes or osl, got {backend!r}")
    if mode == "phong":
        return int(pixels)
    per = _PER_TRIANGLE[mode]
    return int(per * (pixels if backend == "osl" else triangles))


def covered_pixels(rgb):
    """Pixels a study render shows an object in: (H, W, 3+) linear array → int. The study world
    is black, so a pixel with any colour is covered (a pixel lit by nothing, k_a = 0 in shadow,
    is not counted: the count is a lower bound there)."""
    rgb = np.asarray(rgb)
    return int(np.count_nonzero(rgb[..., :3].max(axis=-1) > 0.0))


def median_seconds(seconds):
    """The median of the timed renders (float seconds); ValueError when there are none."""
    seconds = [float(s) for s in seconds]
    if not seconds:
        raise ValueError("median_seconds: no timed renders")
    return float(np.median(seconds))


def mode_label(title, mode, triangles, pixels, seconds, backend="nodes"):
    """The label of one mode's tile, three short lines (they fit a 160-px tile): the mode, what
    it costs, and how long it took saying what was timed, e.g. ``("Gouraud · per vertex",
    "216 lighting evaluations", "0.12 s: median of 3 warm renders")``.

    title : the mode's name as shown; seconds : the warm renders' times.
    """
    n = lighting_evaluations(mode, triangles, pixels, backend)
    return (title, f"{n:,} lighting evaluations",
            f"{median_seconds(seconds):.2f} s: median of {len(seconds)} warm renders")
