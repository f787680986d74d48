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

from .diagnosis import Diagnosis
from .handout import Handout
from .submission import DisplayEvaluation, check_size, encoder, evaluation_of, read_submission

__all__ = ["Diagnosis", "Grade", "grade_image", "grade_submission", "judge_submission"]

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
        from .diagnosis import diagnose

        diag = diagnose(handout, sub)
    return Grade(verdict="PASS" if passed else "FAIL", summary=metrics.summary(),
                 max_abs=float(metrics.max_abs), within_share=float(metrics.share_within),
                 object_pixels=int(metrics.object_pixels), diagnosis=diag,
                 expected_display=np.asarray(judged.image, np.float32),
                 got_display=np.asarray(sub.rgb, np.float32), error=error, failing=failing,
                 space=sub.space, tolerance=float(sub.tolerance), image_path=sub.path,
                 metrics=metrics)
