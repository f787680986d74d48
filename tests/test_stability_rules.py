"""Each numbered stability rule of blender_phong/lighting.py, one parametrised test run against
the four places the formula is written: numpy (lighting._shade_chunk), numba
(blender_phong._kernels.shade_unit), the node graph (addon/builders/common.light_terms,
evaluated by Blender's geometry nodes) and the OSL library (addon/osl/phong_study_lib.osl with
the generated light block, rendered by Cycles). Each backend's terms are compared with the
reference (lighting.shade, float64) and with the values computed by hand in
tests/stability_cases.py.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from stability_cases import CASES, K_A, K_D, K_S, RULES

from blender_phong import lighting
from blender_phong.tolerances import CYCLES_MAX_ABS, HIGH_PRECISION_AGREEMENT
from phong_cli import blender_runner

PROBE = Path(__file__).parent / "blender" / "rules_probe.py"
TERMS = ("ambient", "diffuse", "specular")

#: Blender's backends shade in float32: the tolerance of a Cycles render.
FLOAT32 = ("nodes", "osl")
BLENDER = [pytest.mark.blender, pytest.mark.slow]
BACKENDS = ["numpy", "numba"] + [pytest.param(b, marks=BLENDER) for b in FLOAT32]


def lights_of(case):
    light = case["light"]
    sun = light["type"] == "SUN"
    return lighting.LightArrays(
        kind=np.array([lighting.SUN if sun else lighting.POINT]),
        position=np.array([[0.0, 0.0, 0.0] if sun else light["position"]]),
        direction=np.array([light["direction"] if sun else [0.0, 0.0, 1.0]]),
        radiance=np.array([[1.0, 0.8, 0.5]]), attenuation=np.array([[1.0, 0.0, 0.0]]),
        spot_cos=np.zeros(1), spot_smooth=np.zeros(1))


def material(case):
    """k_a, k_d, k_s: the same for every case (stability_cases.K_*)."""
    del case
    return np.array(K_A), np.array(K_D), np.array(K_S)


def reference(case):
    """lighting.shade as the evaluator calls it (normalising n and e itself), float64."""
    k_a, k_d, k_s = material(case)
    t = lighting.shade(np.array([case["P"]]), np.array([case["n"]]), np.array([case["e"]]),
                       k_a, k_d, k_s, case["exponent"], case["model"] == "BLINN",
                       lights_of(case))
    return np.stack([t.ambient[0], t.diffuse[0], t.specular[0]])


def _numpy(case):
    k_a, k_d, k_s = material(case)
    out = [np.zeros((1, 3)) for _ in TERMS]
    lighting._shade_chunk(np.array([case["P"]]), np.array([case["n"]]), np.array([case["e"]]),
                          k_a, k_d, k_s, case["exponent"], case["model"] == "BLINN",
                          lights_of(case), *out, unit=True)
    return np.stack([o[0] for o in out])


def _numba(case):
    pytest.importorskip("numba")
    from blender_phong import _kernels

    k_a, k_d, k_s = material(case)
    lights = lights_of(case)
    out = [np.zeros((1, 3)) for _ in TERMS]
    _kernels.shade_unit(np.array([case["P"]]), np.array([case["n"]]), np.array([case["e"]]),
                        k_a, k_d, k_s, case["exponent"], case["model"] == "BLINN",
                        lights.is_sun, lights.is_spot, lights.position, lights.direction,
                        lights.radiance, lights.attenuation, lights.spot_cos,
                        lights.spot_smooth, *out)
    return np.stack([o[0] for o in out])


_blender_results = {}


def _blender(backend, tmp_path_factory):
    """Every float32-representable case through Blender at once (one bpy process per backend):
    dict case name → (3, 3) terms."""
    if backend not in _blender_results:
        folder = tmp_path_factory.mktemp(f"rules-{backend}")
        cases = [c for c in CASES if not c["float64_only"]]
        (folder / "cases.json").write_text(json.dumps(cases))
        proc = blender_runner.run_script(PROBE, [backend, str(folder / "cases.json"),
                                                 str(folder / "out.json"), str(folder)],
                                         capture=True, timeout=600)
        assert proc.returncode == 0, proc.stderr[-4000:] + proc.stdout[-2000:]
        got = json.loads((folder / "out.json").read_text())
        _blender_results[backend] = {k: np.array(v) for k, v in got.items()}
    return _blender_results[backend]


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("rule", RULES)
def test_stability_rule(rule, backend, tmp_path_factory):
    """Rule ``rule``'s edge cases give the reference's terms and the hand-computed ones, finite
    and within their bounds (0 ≤ term ≤ c_l k), on ``backend``."""
    cases = [c for c in CASES if c["rule"] == rule]
    tol = CYCLES_MAX_ABS if backend in FLOAT32 else HIGH_PRECISION_AGREEMENT
    ran = 0
    for case in cases:
        if backend in FLOAT32 and case["float64_only"]:
            continue                            # the case says why (beyond float32's range)
        if backend == "numpy":
            got = _numpy(case)
        elif backend == "numba":
            got = _numba(case)
        else:
            got = _blender(backend, tmp_path_factory)[case["name"]]
        hand = np.array([case[t] for t in TERMS])
        assert np.all(np.isfinite(got)), (case["name"], got)
        np.testing.assert_allclose(got, hand, rtol=0, atol=tol, err_msg=case["name"])
        np.testing.assert_allclose(got, reference(case), rtol=0, atol=tol,
                                   err_msg=case["name"])
        ran += 1
    assert ran >= 1


def test_the_reference_is_the_hand_computation():
    """lighting.shade (normalising its inputs) against the hand values, to 1e-9: the table's
    values are right, so a backend that matches them matches the formula."""
    for case in CASES:
        hand = np.array([case[t] for t in TERMS])
        np.testing.assert_allclose(reference(case), hand, rtol=0, atol=HIGH_PRECISION_AGREEMENT,
                                   err_msg=case["name"])
