"""How far a float32 renderer's 8-bit files lie beyond half a step (the margin the 8-bit
tolerance needs), and what share of one-step errors the tolerance catches.

    python benchmarks/grading_margin.py

Renders each test scene's handout at 640×360 with the tests' independent float32 renderer
(tests/handout_renderer.py), quantises it as a student would (round to nearest, sRGB or
linear), and prints per scene: the renderer's largest linear error away from edges, the
largest distance of its 8-bit values beyond ½ step from the exact value (in steps), and the
share of object pixels where a one-step error would be caught. Figures in docs/grading.md.
"""

import pathlib
import sys
import tempfile

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tests"))

import grading_scenes  # noqa: E402
import handout_renderer as hr  # noqa: E402

from blender_phong import handout  # noqa: E402
from blender_phong.imageio import srgb_encode  # noqa: E402
from blender_phong.submission import evaluation_of  # noqa: E402
from blender_phong.tolerances import display_tolerance  # noqa: E402

ENCODE = {"srgb": srgb_encode, "linear": lambda x: np.clip(x, 0, 1)}


def main():
    for name, build in grading_scenes.scenes((640, 360)).items():
        folder = pathlib.Path(tempfile.mkdtemp()) / "h"
        handout.write_handout(build(), folder, reference=False)
        ev = evaluation_of(handout.load_handout(folder))
        img = hr.render(folder).astype(np.float64)
        inner = ~ev.edge
        line = [f"{name:9s} linear error {np.abs(img - ev.image).max(axis=2)[inner].max():.2e}"]
        for enc, f in ENCODE.items():
            q = np.round(f(img) * 255) / 255
            beyond = (np.abs(q - f(ev.image)).max(axis=2)[inner].max() - 0.5 / 255) * 255
            exact = f(ev.image)[ev.coverage] * 255
            to_level = np.abs(exact - np.round(exact))
            caught = np.mean(1 - to_level > display_tolerance(255, enc) * 255)
            line.append(f"{enc}: {max(beyond, 0):.1e} step beyond 1/2, one step caught on "
                        f"{caught:.0%}")
        print("; ".join(line))


if __name__ == "__main__":
    main()
