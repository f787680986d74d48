"""The pictures of docs/grading.md: each catalogued mistake as a student's renderer makes it,
and the grader's heat-map of that image.

    python -m tools.grading_images [OUT_DIR]      # default docs/img/grading

For every mistake the independent renderer of the tests (tests/handout_renderer.py) knows,
and the image-writing ones (sRGB twice or not at all, truncation, a combination), the first
test scene where the mistake is visible (ellipsoid, modes, backlit, ortho) is handed out at
240×135, rendered with the mistake, written as 8-bit sRGB PNG and graded: NAME.png is the
student's image, NAME-diff.png the heat-map (compare.heatmap in display space: red beyond the
tolerance). Prints each one's verdict and diagnosis, and writes catalogue.json (name, scene,
summary, diagnosis) for the table in docs/grading.md.
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import grading_scenes  # noqa: E402
import handout_renderer as hr  # noqa: E402

from blender_phong import compare, grading, handout, imageio  # noqa: E402
from blender_phong.submission import read_submission  # noqa: E402

SIZE = (240, 135)
ORDER = ("ellipsoid", "modes", "backlit", "ortho")
#: image-writing mistakes: (name, renderer mistakes, PNG encoding)
WRITING = [("no-srgb", [], "linear"), ("srgb-twice", [], "srgb-twice"),
           ("flipped+blinn-for-phong", ["flipped", "blinn-for-phong"], "srgb")]


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    out = Path(argv[0]) if argv else ROOT / "docs" / "img" / "grading"
    out.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix="grading-images-"))
    builds = grading_scenes.scenes(SIZE)
    handouts = {}
    for name in ORDER:
        folder = work / name
        handout.write_handout(builds[name](), folder, reference=False)
        handouts[name] = (folder, handout.load_handout(folder))
        imageio.write_png(out / f"correct-{name}.png", hr.render(folder))
    jobs = [(m, [m], "srgb") for m in hr.MISTAKES] + WRITING + [("truncated", None, "srgb")]
    rows = []
    for name, mistakes, encoding in jobs:
        for scene in ORDER:
            folder, h = handouts[scene]
            path = work / f"{name}-{scene}.png"
            if mistakes is None:      # truncation: floor instead of round
                _write_truncated(path, hr.render(folder))
            else:
                hr.write(path, hr.render(folder, mistakes), encoding)
            grade = grading.grade_image(h, path)
            if not grade.passed:
                break
        sub = read_submission(path)
        metrics, judged = grading.judge_submission(h, sub)
        heat = compare.heatmap(sub.rgb, judged, sub.tolerance, metrics._judgement)
        imageio.write_png(out / f"{name}.png", np.round(sub.rgb * 255).astype(np.uint8))
        imageio.write_png(out / f"{name}-diff.png", heat)
        d = grade.diagnosis
        rows.append({"name": name, "scene": scene, "verdict": grade.verdict,
                     "summary": grade.summary, "diagnosis": None if d is None else d.to_dict()})
        print(f"{name:26s} {scene:9s} {grade.verdict} -> {d.name if d else '-'}: "
              f"{d.line if d else grade.summary}")
    (out / "catalogue.json").write_text(json.dumps(rows, indent=1) + "\n")
    return 0


def _write_truncated(path, image):
    data = np.floor(hr.srgb(image.astype(np.float64)) * 255).astype(np.uint8)
    imageio.write_png(path, data)


if __name__ == "__main__":
    sys.exit(main())
