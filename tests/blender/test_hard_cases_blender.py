"""Blender side of the hard cases (docs/hard-cases.md): every case of tests/hard_cases/catalogue.py
in
each of the six variants on Cycles (NODES/OSL × FLAT/GOURAUD/PHONG), and the node variants on
EEVEE for the representative subset (``HardCase.eevee``), rendered by the add-on and compared
with the evaluator on the exported scene files: no NaN/inf pixel, every judged pixel within the
engine's tolerance (or the case's documented wider bound), and the evaluator-side checks on the
exported scene too. One Blender process per engine renders everything (tests/hard_cases/
render_cases.py); two identical renders must be bitwise identical.
"""

from __future__ import annotations

import json
import platform
from pathlib import Path

import numpy as np
import pytest
from hard_cases import catalogue, report, verdict

from blender_phong import imageio
from phong_cli import blender_runner

RUNNER = Path(__file__).resolve().parents[1] / "hard_cases" / "render_cases.py"
OUT = Path(__file__).resolve().parents[2] / "out" / "test" / \
    f"hard_cases_blender_{platform.python_version_tuple()[0]}{platform.python_version_tuple()[1]}"

CYCLES_VARIANTS = [f"{b}:{m}" for b in ("NODES", "OSL") for m in ("FLAT", "GOURAUD", "PHONG")]
EEVEE_VARIANTS = [f"NODES:{m}" for m in ("FLAT", "GOURAUD", "PHONG")]

#: Measured add-on defects (see docs/hard-cases.md, "Known failures"): expected to fail until
#: fixed; strict, so a fix turns them into a failure that asks for the entry to go.
#: (case, engine, backend, mode) → why it is expected to fail (strict xfail: a fix shows up)
KNOWN = {}


def _params():
    out = []
    for case in catalogue.CASES:
        for v in CYCLES_VARIANTS:
            out.append(("cycles", case, v))
        if case.eevee:
            for v in EEVEE_VARIANTS:
                out.append(("eevee", case, v))
    params = []
    for engine, case, v in out:
        backend, mode = v.split(":")
        marks = [pytest.mark.slow, pytest.mark.blender]
        why = KNOWN.get((case.name, engine, backend, mode))
        if why:
            marks.append(pytest.mark.xfail(reason=why, strict=True))
        params.append(pytest.param(engine, case, v, marks=marks,
                                   id=f"{case.name}-{engine}-{backend.lower()}-{mode.lower()}"))
    return params


_MANIFESTS = {}


def _manifest(engine):
    """Render every case for ``engine`` in one Blender process (once per run)."""
    if engine in _MANIFESTS:
        return _MANIFESTS[engine]
    folder = OUT
    folder.mkdir(parents=True, exist_ok=True)
    if engine == "cycles":
        names, variants = ["--repeat"] + [c.name for c in catalogue.CASES], CYCLES_VARIANTS
    else:
        names, variants = [c.name for c in catalogue.CASES if c.eevee], EEVEE_VARIANTS
    proc = blender_runner.run_script(RUNNER, [str(folder), engine.upper(), ",".join(variants)]
                                     + names, timeout=1800, capture=True)
    path = folder / f"manifest-{engine}.json"
    assert proc.returncode == 0 and path.exists(), \
        f"the Blender runner failed (exit {proc.returncode}):\n{proc.stdout[-3000:]}\n" \
        f"{proc.stderr[-3000:]}"
    manifest = json.loads(path.read_text())
    _MANIFESTS[engine] = manifest
    return manifest


@pytest.fixture(scope="module")
def hard_report(request):
    return report.get(request.config)


@pytest.mark.parametrize("engine, case, variant", _params())
def test_hard_case_in_blender(engine, case, variant, hard_report):
    manifest = _manifest(engine)
    hard_report.blender_version = manifest["blender"]
    backend, mode = variant.split(":")
    run = next(r for r in manifest["runs"] if r["case"] == case.name and r["backend"] == backend
               and r["mode"] == mode)
    try:
        row = verdict.judge(case, run)
    except Exception as exc:
        row = {"case": case.name, "engine": engine, "backend": backend, "mode": mode,
               "passed": False, "error": f"{type(exc).__name__}: {exc}"}
        hard_report.add("blender", row)
        raise
    row["known"] = KNOWN.get((case.name, engine, backend, mode))
    hard_report.add("blender", row)
    assert "error" not in row, row["error"]
    assert row["nonfinite"] == 0
    assert row["passed"], row["summary"]


@pytest.mark.slow
@pytest.mark.blender
def test_two_identical_study_renders_are_bitwise_identical(hard_report):
    rep = _manifest("cycles").get("repeat")
    assert rep is not None
    a, b = imageio.read_render(rep["first"]), imageio.read_render(rep["second"])
    assert set(a.layers) == set(b.layers)
    same = all(np.array_equal(a.layers[k], b.layers[k]) for k in a.layers)
    hard_report.add("determinism", {"case": "exponent_zero", "variant": CYCLES_VARIANTS[0],
                                    "layers": sorted(a.layers), "identical": bool(same)})
    assert same
