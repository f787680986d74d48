"""The lighting model against closed forms, and its stability rules.

Every expected number here is computed by hand (or with Python floats) from the lecture's
formula, never by calling the code under test a second way.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from blender_phong.lighting import length, normalize
from blender_phong.scene import Light


def point_light(pos, color=(1.0, 1.0, 1.0), intensity=1.0, attenuation=None):
    M = np.eye(4)
    M[:3, 3] = pos
    return Light(matrix_world=M, type="POINT", color=color, intensity=intensity,
                 attenuation=attenuation)


def sun(towards, color=(1.0, 1.0, 1.0), intensity=1.0):
    """A sun whose world +Z axis (the direction L towards it) is ``towards``."""
    z = np.asarray(towards, float)
    z = z / np.linalg.norm(z)
    x = np.cross([0.0, 1.0, 0.0] if abs(z[1]) < 0.9 else [1.0, 0.0, 0.0], z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    M = np.eye(4)
    M[:3, 0], M[:3, 1], M[:3, 2] = x, y, z
    return Light(matrix_world=M, type="SUN", color=color, intensity=intensity)


KA, KD, KS = (0.1, 0.2, 0.3), (0.5, 0.6, 0.7), (0.25, 0.35, 0.45)
ORIGIN, UP = [[0.0, 0.0, 0.0]], [[0.0, 0.0, 1.0]]


def one(terms):
    return terms.ambient[0], terms.diffuse[0], terms.specular[0]


def test_lambert_at_normal_incidence_and_specular_peak_where_R_equals_e(shade):
    # Light and eye straight above: n·L = 1 and R = n = e, so every term is at its maximum.
    a, d, s = one(shade(ORIGIN, UP, UP, KA, KD, KS, 20.0, False, [point_light([0, 0, 3])]))
    np.testing.assert_allclose(a, KA, rtol=0, atol=1e-15)
    np.testing.assert_allclose(d, KD, rtol=0, atol=1e-15)
    np.testing.assert_allclose(s, KS, rtol=0, atol=1e-15)


def test_lambert_cosine_law_at_60_degrees(shade):
    light = sun([math.sin(math.radians(60)), 0.0, math.cos(math.radians(60))])
    _, d, s = one(shade(ORIGIN, UP, UP, KA, KD, (0, 0, 0), 8.0, False, [light]))
    np.testing.assert_allclose(d, np.array(KD) * 0.5, atol=1e-15)
    np.testing.assert_array_equal(s, 0.0)


def test_phong_specular_off_peak_closed_form(shade):
    # L at 30° from n in the xz-plane, e at 10° on the other side: R is at −30°,
    # so R·e = cos(20°).
    t30, t10 = math.radians(30), math.radians(10)
    light = sun([math.sin(t30), 0, math.cos(t30)])
    eye = [[-math.sin(t10), 0, math.cos(t10)]]
    p = 16.0
    _, _, s = one(shade(ORIGIN, UP, eye, KA, KD, KS, p, False, [light]))
    np.testing.assert_allclose(s, np.array(KS) * math.cos(math.radians(20)) ** p, rtol=1e-13)


def test_blinn_versus_phong_on_a_known_configuration(shade):
    # L at 40°, e at 0° (straight up): Phong's R·e = cos(40°); Blinn's h is at 20°,
    # so n·h = cos(20°). Blinn's highlight is wider at the same exponent.
    t = math.radians(40)
    light = sun([math.sin(t), 0, math.cos(t)])
    p = 10.0
    _, _, s_phong = one(shade(ORIGIN, UP, UP, KA, KD, KS, p, False, [light]))
    _, _, s_blinn = one(shade(ORIGIN, UP, UP, KA, KD, KS, p, True, [light]))
    np.testing.assert_allclose(s_phong, np.array(KS) * math.cos(t) ** p, rtol=1e-13)
    np.testing.assert_allclose(s_blinn, np.array(KS) * math.cos(t / 2) ** p, rtol=1e-13)
    assert np.all(s_blinn > s_phong)


def test_ambient_alone_when_the_light_is_behind(shade):
    a, d, s = one(shade(ORIGIN, UP, UP, KA, KD, KS, 1.0, False, [point_light([0, 0, -2])]))
    np.testing.assert_allclose(a, KA, atol=1e-15)
    np.testing.assert_array_equal(d, 0.0)
    np.testing.assert_array_equal(s, 0.0)


def test_sum_over_lights_and_light_colour_times_intensity(shade):
    l1 = point_light([0, 0, 1], color=(1.0, 0.5, 0.0), intensity=2.0)
    l2 = sun([0, 0, 1], color=(0.0, 1.0, 1.0), intensity=0.5)
    t = shade(ORIGIN, UP, UP, KA, KD, KS, 4.0, False, [l1, l2])
    c = np.array([2.0, 1.0, 0.0]) + np.array([0.0, 0.5, 0.5])
    expect = c * (np.array(KA) + np.array(KD) + np.array(KS))
    np.testing.assert_allclose(t.total[0], expect, atol=1e-14)


def test_attenuation_scales_the_whole_light(shade):
    light = point_light([0, 0, 2], attenuation=(1.0, 0.5, 0.25))
    t = shade(ORIGIN, UP, UP, KA, KD, KS, 4.0, False, [light])
    factor = 1.0 / (1.0 + 0.5 * 2 + 0.25 * 4)
    np.testing.assert_allclose(t.ambient[0], np.array(KA) * factor, atol=1e-15)
    np.testing.assert_allclose(t.total[0], factor * (np.array(KA) + KD + np.array(KS)),
                               atol=1e-15)


# ---- stability rules -----------------------------------------------------------------------


def test_rule_fractional_exponent_with_negative_base_is_zero_not_nan(shade):
    # L at 60° and e at 60° on the same side: R·e = cos(120°) < 0; p = 0.5 would be NaN unclamped.
    t = math.radians(60)
    light = sun([math.sin(t), 0, math.cos(t)])
    eye = [[math.sin(t), 0, math.cos(t)]]
    _, _, s = one(shade(ORIGIN, UP, eye, KA, KD, KS, 0.5, False, [light]))
    np.testing.assert_array_equal(s, 0.0)


def test_rule_no_specular_on_unlit_side_even_with_huge_ks(shade):
    # Light just below the horizon, eye placed at its mirror: R·e would be ≈ 1.
    t = math.radians(95)
    light = sun([math.sin(t), 0, math.cos(t)])
    eye = [[-math.sin(t), 0, math.cos(t)]]  # where R would point if n·L < 0 were not refused
    _, d, s = one(shade(ORIGIN, UP, eye, KA, KD, (1e6, 1e6, 1e6), 1.0, False, [light]))
    np.testing.assert_array_equal(d, 0.0)
    np.testing.assert_array_equal(s, 0.0)


def test_rule_exponent_zero_gives_ks_on_the_whole_lit_side(shade):
    # R·e < 0 here, yet x^0 = 1: the lit side gets k_s, the unlit side nothing.
    t = math.radians(60)
    lit = sun([math.sin(t), 0, math.cos(t)])
    eye = [[math.sin(t), 0, math.cos(t)]]
    _, _, s = one(shade(ORIGIN, UP, eye, KA, KD, KS, 0.0, False, [lit]))
    np.testing.assert_allclose(s, KS, atol=0)
    _, _, s = one(shade(ORIGIN, UP, eye, KA, KD, KS, 0.0, False, [sun([0, 0, -1])]))
    np.testing.assert_array_equal(s, 0.0)


def test_rule_light_at_the_shading_point_contributes_ambient_only(shade):
    a, d, s = one(shade(ORIGIN, UP, UP, KA, KD, KS, 8.0, False, [point_light([0, 0, 0])]))
    np.testing.assert_allclose(a, KA, atol=0)
    np.testing.assert_array_equal(d, 0.0)
    np.testing.assert_array_equal(s, 0.0)


def test_rule_zero_normal_and_zero_eye_are_finite(shade):
    t = shade(ORIGIN, [[0.0, 0, 0]], [[0.0, 0, 0]], KA, KD, KS, 3.0, False,
              [point_light([0, 0, 1])])
    assert np.all(np.isfinite(t.total))
    np.testing.assert_array_equal(t.diffuse, 0.0)


def test_huge_exponents_stay_finite_and_peak_is_exact(shade):
    for p in (1e4, 1e6):
        _, _, s = one(shade(ORIGIN, UP, UP, KA, KD, KS, p, False, [point_light([0, 0, 1])]))
        np.testing.assert_allclose(s, KS, atol=1e-12)
        off = sun([0.01, 0, 1])
        _, _, s = one(shade(ORIGIN, UP, UP, KA, KD, KS, p, False, [off]))
        expect = math.cos(math.atan(0.01)) ** p  # e = n, so R·e = cos θ
        np.testing.assert_allclose(s, np.array(KS) * expect, rtol=1e-6, atol=1e-300)


def test_grazing_light(shade):
    light = sun([1.0, 0.0, 1e-7])
    _, d, _ = one(shade(ORIGIN, UP, UP, KA, KD, KS, 8.0, False, [light]))
    np.testing.assert_allclose(d, np.array(KD) * 1e-7, rtol=1e-6)


def test_normalize_and_length_are_safe_at_extremes():
    v = np.array([[1e200, 1e200, 0.0], [1e-200, 0.0, 0.0], [0.0, 0.0, 0.0], [3.0, 4.0, 0.0]])
    n = normalize(v)
    np.testing.assert_allclose(n[0], [2 ** -0.5, 2 ** -0.5, 0], atol=1e-15)
    np.testing.assert_allclose(n[1], [1, 0, 0], atol=0)
    np.testing.assert_array_equal(n[2], 0.0)
    np.testing.assert_allclose(length(v), [math.sqrt(2) * 1e200, 1e-200, 0.0, 5.0], rtol=1e-15)


def test_a_tiny_vector_keeps_its_direction_whatever_its_neighbours(shade):
    """Rule 5 for a vector whose square underflows to 0 (|v| < 1e-162): alone, or beside
    ordinary vectors, it is pre-scaled, not taken for zero (found by tests/test_accel.py: the
    answer depended on whether another vector in the same array needed scaling)."""
    tiny = np.array([2.4e-168, 0.0, 0.0])
    for v in (tiny[None], np.array([tiny, [0.0, 3.0, 4.0]]),
              np.array([tiny, [0.0, 5e-146, 0.0]])):
        np.testing.assert_allclose(normalize(v)[0], [1.0, 0.0, 0.0], rtol=1e-15)
        np.testing.assert_allclose(length(v)[0], 2.4e-168, rtol=1e-15)
    np.testing.assert_array_equal(normalize(np.array([[0.0, 0.0, 0.0], [1.0, 0, 0]]))[0], 0.0)
    # the Blinn half vector of L = −e + a tiny sideways part keeps that part's direction
    n = normalize(np.array([[1.0, 0.0, -1.0]]))
    e = np.array([[2.4e-168, 0.0, 1.0]])
    t = shade([[0.0, 0.0, 0.0]], n, e, 0.0, 0.0, 1.0, 0.5, True, [sun((0.0, 0.0, -1.0))],
              unit=True)
    assert t.specular[0, 0] == pytest.approx(math.sqrt(math.sqrt(0.5)), rel=1e-12)


def test_shapes_broadcast_over_leading_dimensions(shade):
    pts = np.zeros((4, 5, 3))
    t = shade(pts, [0, 0, 1], [0, 0, 1], KA, KD, KS, 2.0, False, [point_light([0, 0, 1])])
    assert t.total.shape == (4, 5, 3)
    with pytest.raises(ValueError, match="points"):
        shade(np.zeros((4, 2)), UP, UP, KA, KD, KS, 2.0, False, [])
    with pytest.raises(ValueError, match="exponent"):
        shade(ORIGIN, UP, UP, KA, KD, KS, -1.0, False, [])


# ---- property-based: random and extreme inputs ---------------------------------------------

finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)
extreme = st.one_of(finite, st.sampled_from([0.0, -0.0, 1e-300, -1e-300, 1e100, -1e100]))
vec3 = hnp.arrays(np.float64, (3,), elements=extreme)
colour = hnp.arrays(np.float64, (3,), elements=st.floats(0, 1e3, allow_nan=False))
exponents = st.one_of(st.floats(0, 1e6, allow_nan=False),
                      st.sampled_from([0.0, 0.5, 1.0, 1e4, 1e6]))


@settings(max_examples=400, deadline=None)
@given(P=vec3, n=vec3, e=vec3, light_pos=vec3, sun_dir=vec3, ka=colour, kd=colour, ks=colour,
       p=exponents, blinn=st.booleans(), intensity=st.floats(0, 1e4, allow_nan=False))
def test_no_nan_and_every_term_within_its_bound(P, n, e, light_pos, sun_dir, ka, kd, ks, p,
                                                blinn, intensity, shade):
    lights = [point_light(light_pos, intensity=intensity)]
    if np.linalg.norm(sun_dir) > 1e-100:
        lights.append(sun(sun_dir, intensity=intensity))
    t = shade(P[None], n[None], e[None], ka, kd, ks, p, blinn, lights)
    c = intensity * len(lights)
    for term in (t.ambient, t.diffuse, t.specular, t.total):
        assert np.all(np.isfinite(term))
        assert np.all(term >= 0)
    # each term is bounded by its coefficient times the summed light colour
    assert np.all(t.ambient <= ka * c * (1 + 1e-12) + 1e-300)
    assert np.all(t.diffuse <= kd * c * (1 + 1e-12) + 1e-300)
    assert np.all(t.specular <= ks * c * (1 + 1e-12) + 1e-300)
