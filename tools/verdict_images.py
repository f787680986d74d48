"""The pictures of docs/verdict.md, from real Blender renders: heat-maps of edge-heavy study
renders judged by the verdict rule, and of wrong renders failing.

    python -m tools.verdict_images [OUT_DIR]      # default docs/img/verdict

Renders a few scenes of tests/verdict_scenes.py with the add-on in Cycles (bpy in a child
process, tests/blender/verdict_runner.py), verifies each on the scene files the add-on exported,
and makes for each NAME: NAME-render.png (the render, enlarged), NAME-diff.png (the heat-map
``blender-phong verify`` writes) and NAME-candidates.png (the pixels with a second candidate,
orange: those the old rule excused), writing those docs/verdict.md shows (``SHOWN``); prints
each one's summary line. Then two wrong renders made
from the torus render (one pixel off by 2 × tolerance, and the whole render shifted by a pixel).
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import verdict_scenes  # noqa: E402

from blender_phong import compare, imageio  # noqa: E402
from blender_phong.evaluate import evaluate  # noqa: E402
from blender_phong.scene import Scene  # noqa: E402
from phong_cli import blender_runner  # noqa: E402

#: (picture name, scene, size, mode): edge-heavy, all at sizes users pick for a quick check.
PICTURES = [("grid-flat-64x48", "grid", (64, 48), "flat"),
            ("slivers-phong-64x48", "slivers", (64, 48), "phong"),
            ("dense-gouraud-32x24", "dense", (32, 24), "gouraud"),
            ("torus-phong-160x120", "torus", (160, 120), "phong")]


CANDIDATE_ORANGE = np.array([1.0, 0.45, 0.0])

#: The pictures docs/verdict.md shows; the others are computed (their summaries printed) but not
#: written, so docs/img/verdict holds only what a page uses.
SHOWN = {"dense-gouraud-32x24-candidates", "dense-gouraud-32x24-diff", "grid-flat-64x48-diff",
         "torus-one-pixel-off-diff", "torus-shifted-diff"}


def _write_png(folder, name, image, **kwargs):
    if name in SHOWN:
        imageio.write_png(folder / f"{name}.png", image, **kwargs)


def enlarge(rgb, k):
    return np.repeat(np.repeat(rgb, k, axis=0), k, axis=1)


def mid_face(ev, away=2):
    """The first object pixel, in reading order from the image's middle row, whose
    (2·away+1)² block shows one triangle and has no second candidate."""
    t = ev.triangle
    h, w = t.shape
    for y in list(range(h // 2, h - away)) + list(range(away, h // 2)):
        for x in range(away, w - away):
            block = t[y - away:y + away + 1, x - away:x + away + 1]
            if block[0, 0] >= 0 and (block == block[0, 0]).all() and \
                    not ev.edge[y - away:y + away + 1, x - away:x + away + 1].any():
                return x, y
    raise SystemExit("no mid-face pixel")


def main(argv):
    out = Path(argv[0]) if argv else ROOT / "docs" / "img" / "verdict"
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        jobs = []
        for name, scene, size, mode in PICTURES:
            verdict_scenes.scene(scene, size, mode).save(tmp / f"{name}.json")
            jobs.append({"key": name, "scene": str(tmp / f"{name}.json"),
                         "dir": str(tmp / name), "engine": "CYCLES", "backend": "NODES"})
        (tmp / "jobs.json").write_text(json.dumps(jobs))
        proc = blender_runner.run_script(ROOT / "tests" / "blender" / "verdict_runner.py",
                                         [str(tmp / "jobs.json")], capture=True, timeout=1800)
        if proc.returncode != 0:
            raise SystemExit(f"the Blender runner failed:\n{proc.stderr[-3000:]}")
        for name, _, size, _ in PICTURES:
            folder = tmp / name
            scene = Scene.load(folder / "scene.json")
            ev = evaluate(scene)
            rgb = np.asarray(imageio.read_render(folder / "render.exr").rgb, np.float64)
            tol = compare.default_tolerance(scene.render.engine)
            m = compare.compare(rgb, ev, tol)
            k = max(1, min(8, 256 // size[1]))
            _write_png(out, f"{name}-render", enlarge(rgb, k))
            _write_png(out, f"{name}-diff", compare.heatmap(rgb, ev, tol), encode=False)
            print(f"{name}: {m.summary()}")
            # where the old rule excused pixels: every pixel with a second candidate, orange
            has = ev.edge & ev.coverage
            shown = 0.35 * rgb + 0.65 * np.where(has[..., None], CANDIDATE_ORANGE, 0.0)
            _write_png(out, f"{name}-candidates", enlarge(shown, k))
            print(f"  {int(has.sum())} of {int(ev.coverage.sum())} object pixels "
                  f"({has.sum() / max(1, ev.coverage.sum()):.1%}) have a second candidate")
            if name.startswith("torus"):
                torus = (folder, ev, rgb, tol)
        folder, ev, rgb, tol = torus
        bad = rgb.copy()
        x, y = mid_face(ev)
        bad[y, x, 1] += 2 * tol
        shifted = np.roll(rgb, 1, axis=1)
        for name, wrong in (("torus-one-pixel-off", bad), ("torus-shifted", shifted)):
            m = compare.compare(wrong, ev, tol)
            _write_png(out, f"{name}-diff", compare.heatmap(wrong, ev, tol), encode=False)
            print(f"{name}: {m.summary()}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
