"""Judge one Blender render of a hard case against the evaluator (plain-venv side only: it reads
EXR files through PyPI OpenImageIO, so it must never run inside a bpy process)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from blender_phong import compare, imageio
from blender_phong.evaluate import evaluate
from blender_phong.scene import Scene

from . import checks


def tolerance(case, engine):
    """(tolerance, reason or None) for ``case`` on ``engine`` ('cycles' | 'eevee')."""
    if engine in case.bounds:
        return case.bounds[engine]
    return compare.default_tolerance(engine), None


def judge(case, run):
    """Compare the render in ``run['dir']`` with the evaluator on the exported scene.

    Also runs the evaluator-side checks (finite, bounds, longdouble reference) on the exported
    scene, which for the Blender-processed cases (quads, subdivision, ...) is the only scene that
    has Blender's triangles. Returns a JSON-ready dict; ``passed`` says whether it passed.
    """
    folder = Path(run["dir"])
    engine = run["engine"]
    out = {"case": case.name, "engine": engine, "backend": run["backend"], "mode": run["mode"]}
    if "error" in run:
        return {**out, "passed": False, "error": run["error"]}
    scene = Scene.load(folder / "scene.json")
    ev = evaluate(scene)
    checks.check_finite_and_bounds(scene, ev)
    ref_diff, n_obj, _ = checks.compare_with_reference(scene, ev, checks.sample_pixels(ev))
    image = imageio.read_render(folder / "render.exr")
    rgb = np.asarray(image.rgb, dtype=np.float64)
    tol, reason = tolerance(case, engine)
    metrics = compare.compare(rgb, ev, tol, aovs=image.aovs)
    out.update({
        "passed": bool(metrics.passed()), "tolerance": tol, "reason": reason,
        "rule": metrics.rule(), "max_abs": metrics.max_abs, "rmse": metrics.rmse,
        "share_within": metrics.share_within,
        "second_candidate_pixels": metrics.second_candidate_pixels,
        "object_pixels": metrics.object_pixels, "nonfinite": metrics.nonfinite,
        "background_max_abs": metrics.background_max_abs,
        "aov_max_abs": {k: v.max_abs for k, v in metrics.aovs.items()},
        "worst": metrics.worst, "reference_max_diff": ref_diff, "reference_pixels": n_obj,
        "summary": metrics.summary(),
    })
    if not metrics.passed():
        # the render, the reference and the heat-map beside the render, as render tests do
        doc = compare.report(metrics, render_path=folder / "render.exr",
                             scene_path=folder / "scene.json", evaluation=ev, engine=engine)
        out["report"] = [str(p) for p in compare.write_report(folder / "verify", rgb, ev,
                                                              metrics, doc, images=True)]
    return out
