"""A stand-in for ``blender_phong.handout`` / ``blender_phong.grading`` while they are being
written on another branch: the agreed API over the evaluator's own scene files, so the class
report can be built and tested before them. ``class_report`` uses the real modules whenever
they import; this module goes once they land.

The handout is ``handout.load_handout``'s; the verdict here is ``compare.compare`` on the linear
image (no 8-bit display space, no diagnosis).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import compare, imageio
from .evaluate import evaluate


def _evaluation(handout):
    """The handout's evaluation, made once and shared by every image graded against it."""
    if "evaluation" not in handout.cache:
        handout.cache["evaluation"] = evaluate(handout.scene)
    return handout.cache["evaluation"]


@dataclass
class Grade:
    verdict: str
    summary: str
    max_abs: float
    within_share: float
    object_pixels: int
    diagnosis: object
    expected_display: np.ndarray
    got_display: np.ndarray
    error: np.ndarray
    failing: np.ndarray
    space: str
    tolerance: float


def grade_image(handout, image_path, *, encoding=None):
    render = imageio.read_render(image_path)
    ev = _evaluation(handout)
    if tuple(render.size) != tuple(handout.scene.camera.size):
        w, h = handout.scene.camera.size
        raise compare.CompareError(f"{image_path} is {render.size[0]}x{render.size[1]} pixels, "
                                   f"the handout renders {w}x{h}")
    rgb = render.rgb
    tol = compare.default_tolerance(handout.scene.render.engine)
    m = compare.compare(rgb, ev, tol)
    j = m._judgement or compare.judge(rgb, ev.image)
    best = np.where(np.isfinite(j.best), j.best, np.inf).astype(np.float32)
    return Grade("PASS" if m.passed() else "FAIL", m.summary(), m.max_abs, m.share_within,
                 m.object_pixels, None, np.asarray(ev.image, np.float32),
                 np.asarray(rgb, np.float32), best, ~(best <= tol), "linear", tol)


def explain_pixel(handout, x, y, image_path=None):
    ev = _evaluation(handout)
    out = {"pixel": {"x": int(x), "y": int(y)}, "triangle": int(ev.triangle[y, x]),
           "terms": {"ambient": ev.ambient[y, x].tolist(), "diffuse": ev.diffuse[y, x].tolist(),
                     "specular": ev.specular[y, x].tolist()},
           "expected": ev.image[y, x].tolist()}
    if image_path is not None:
        out["got"] = imageio.read_render(image_path).rgb[y, x].tolist()
    return out
