"""Evaluator side of the hard cases (docs/hard-cases.md): for every case of
tests/hard_cases/catalogue.py, every shading mode and each backend (numpy, numba: the
``backend`` fixture), the evaluation has no NaN or inf, every term lies within its bound
Σ_l c_l k, the sampled pixels agree with an independent longdouble ray caster and formula
(tests/hard_cases/reference.py) within tolerances.HIGH_PRECISION_AGREEMENT, and the case's own
right answer holds (its ``check``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hard_cases import catalogue, checks, report
from hypothesis import given, settings
from hypothesis import strategies as st

from blender_phong.evaluate import evaluate
from blender_phong.scene import Light
from blender_phong.tolerances import HIGH_PRECISION_AGREEMENT


@pytest.fixture(scope="module")
def hard_report(request):
    return report.get(request.config)


@pytest.mark.parametrize("mode", catalogue.MODES)
@pytest.mark.parametrize("case", catalogue.CASES, ids=lambda c: c.name)
def test_hard_case_on_the_evaluator(case, mode, backend, hard_report):
    scene = case.scene(mode)
    row = {"case": case.name, "mode": mode, "backend": backend.name, "passed": False}
    try:
        ev = evaluate(scene, backend=backend)
        checks.check_finite_and_bounds(scene, ev)
        pixels = checks.sample_pixels(ev, case.probes)
        worst, n_obj, n_bg = checks.compare_with_reference(scene, ev, pixels)
        assert n_obj >= min(100, int((ev.coverage & ~ev.edge).sum()))
        if case.check is not None:
            case.check(scene, ev, mode)
        row.update(passed=True, reference_max_diff=worst, reference_pixels=n_obj,
                   background_pixels=n_bg)
    finally:
        hard_report.add("evaluator", row)
    assert worst <= HIGH_PRECISION_AGREEMENT


def test_the_catalogue_covers_issue_4():
    names = {c.name for c in catalogue.CASES}
    assert len(names) == len(catalogue.CASES) == 30
    assert {c.name for c in catalogue.CASES if c.eevee} <= names
    for c in catalogue.CASES:
        assert c.title and c.stresses and c.answer
        sc = c.build()
        # one small size for every case: CI stays quick, and no case is sized for its edges
        assert sc.camera.size == (catalogue.WIDTH, catalogue.HEIGHT)
        for engine, (tol, reason) in c.bounds.items():
            assert engine in ("cycles", "eevee") and tol > 0 and len(reason) > 40


def test_reference_hand_computed_pixel():
    """The reference itself against numbers computed by hand: an orthographic camera over the
    plane z = 0, one sun at 60° from the normal, the pixel's point lit by the Lambert law."""
    case = catalogue.BY_NAME["corner_normals_cancel"]
    scene = case.scene("flat")
    scene.lights = [catalogue._sun((math.sin(math.pi / 3), 0.0, math.cos(math.pi / 3)))]
    from hard_cases.reference import Reference
    s = Reference(scene).pixel(*catalogue.CANCEL_PROBE)
    kd = scene.materials[0].diffuse
    np.testing.assert_allclose(np.asarray(s.diffuse, float), kd * 0.5, rtol=1e-15)
    np.testing.assert_allclose(float(s.depth), 5.0, rtol=1e-15)


# -- property tests the hard cases call for --------------------------------------------------

exponents = st.one_of(st.sampled_from([0.0, 0.5, 1.0, 1e4, 1e6]),
                      st.floats(0.0, 1e6, allow_nan=False))


def _sun_towards(v):
    return catalogue._sun(v)


@settings(max_examples=300, deadline=None)
@given(eps=st.floats(1e-12, 1e-3), p=exponents, ks=st.floats(0.0, 10.0))
def test_grazing_sun_diffuse_is_exactly_linear_in_n_dot_L(eps, p, ks, shade):
    light = _sun_towards((math.sqrt(1 - eps * eps), 0.0, eps))
    t = shade([[0.0, 0.0, 0.0]], [[0.0, 0.0, 1.0]], [[-0.6, 0.0, 0.8]], 0.0, 1.0, ks, p, False,
              [light])
    assert np.isfinite(t.total).all()
    np.testing.assert_allclose(t.diffuse[0], eps, rtol=1e-9)
    assert 0.0 <= t.specular[0, 0] <= ks


@settings(max_examples=300, deadline=None)
@given(z=st.floats(-1.0, -1e-9), p=exponents, ks=st.floats(0.0, 1e3))
def test_light_behind_never_leaks_specular(z, p, ks, shade):
    light = _sun_towards((0.3, 0.1, z))
    t = shade([[0.0, 0.0, 0.0]], [[0.0, 0.0, 1.0]], [[-0.3, -0.1, 0.9]], 0.1, 1.0, ks, p, False,
              [light])
    assert t.diffuse[0, 0] == 0.0 and t.specular[0, 0] == 0.0


@settings(max_examples=200, deadline=None)
@given(intensity=st.floats(0.0, 1e6), p=exponents)
def test_intensity_scales_every_term_linearly(intensity, p, shade):
    M = np.eye(4)
    M[:3, 3] = (0.5, -0.3, 2.0)
    one = Light(matrix_world=M, intensity=1.0)
    big = Light(matrix_world=M, intensity=intensity)
    args = ([[0.0, 0.0, 0.0]], [[0.1, 0.0, 1.0]], [[0.0, -0.2, 1.0]], 0.05, 0.7, 0.4, p, False)
    a, b = shade(*args, [one]), shade(*args, [big])
    for x, y in ((a.ambient, b.ambient), (a.diffuse, b.diffuse), (a.specular, b.specular)):
        np.testing.assert_allclose(y, x * intensity, rtol=1e-12, atol=1e-300)
