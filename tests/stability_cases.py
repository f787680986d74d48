"""The edge case of each numbered stability rule of blender_phong/lighting.py, with its terms
computed by hand: shared by tests/test_stability_rules.py (numpy, numba) and the Blender side,
tests/blender/rules_probe.py (the node graph, the OSL library). Pure data and arithmetic: no
import of the code under test.

A case is one shading point and one light: P, the unit normal n, the unit eye vector e (except
where a case says otherwise), the light (a SUN's direction towards it, or a POINT's position;
c_l = C below, no attenuation; where the case sits on a knife edge the light is a POINT, whose L
is exact in float32 too), the material (K_A, K_D, K_S, exponent p, model) and the three
terms written out.
"""

from __future__ import annotations

import math

C = (1.0, 0.8, 0.5)
K_A = (0.1, 0.2, 0.3)
K_D = (0.5, 0.4, 0.3)
K_S = (0.6, 0.7, 0.8)
S = math.sqrt(0.5)


def _times(scale, k):
    return [scale * c * x for c, x in zip(C, k)]


def _case(name, rule, P, n, e, light, p, diffuse, specular, model="PHONG", float64_only=""):
    """diffuse, specular: the factors (max(n·L, 0) and the lobe) by hand; ambient is C·K_A."""
    return {"name": name, "rule": rule, "P": list(P), "n": list(n), "e": list(e),
            "light": light, "exponent": float(p), "model": model,
            "ambient": _times(1.0, K_A), "diffuse": _times(diffuse, K_D),
            "specular": _times(specular, K_S), "float64_only": float64_only}


def sun(direction):
    return {"type": "SUN", "direction": list(direction)}


def point(position):
    return {"type": "POINT", "position": list(position)}


UP = (0.0, 0.0, 1.0)
ORIGIN = (0.0, 0.0, 0.0)
#: L at 45° in the xz-plane: n·L = √½, R = 2(n·L)n − L = (−√½, 0, √½).
SLANT = (S, 0.0, S)

CASES = [
    # 1. clamp before pow
    _case("fractional p, negative base", 1, ORIGIN, UP, (1.0, 0.0, 0.0), sun(SLANT), 0.5,
          diffuse=S, specular=0.0),              # R·e = −√½ → 0, not NaN
    _case("base above 1, huge p", 1, ORIGIN, UP, (0.0, 0.0, 1.0001), sun(UP), 1e6,
          diffuse=1.0, specular=1.0),            # R·e = 1.0001 → 1 (float32 rounds a unit
    #                                              R·e a few ulps over 1; 1.0001^1e6 = e^100)
    # 2. no specular where n·L ≤ 0
    _case("unlit side, e on R", 2, ORIGIN, UP, (-S, 0.0, -S), point((1.0, 0.0, -1.0)), 4.0,
          diffuse=0.0, specular=0.0),            # R·e = 1 but n·L = −√½
    _case("grazing, n·L = 0", 2, ORIGIN, UP, (-1.0, 0.0, 0.0), point((1.0, 0.0, 0.0)), 4.0,
          diffuse=0.0, specular=0.0),            # R = −L, R·e = 1 but n·L = 0
    # 3. x⁰ = 1
    _case("p = 0, base 0", 3, ORIGIN, UP, (1.0, 0.0, 0.0), sun(SLANT), 0.0,
          diffuse=S, specular=1.0),              # clamp(−√½) = 0, 0⁰ = 1
    _case("p = 0, unlit", 3, ORIGIN, UP, UP, point((1.0, 0.0, -1.0)), 0.0,
          diffuse=0.0, specular=0.0),
    # 4. a light closer than LIGHT_AT_POINT (1e-12) contributes ambient only
    _case("light on the point", 4, ORIGIN, UP, UP, point(ORIGIN), 4.0,
          diffuse=0.0, specular=0.0),
    _case("light at half LIGHT_AT_POINT", 4, ORIGIN, UP, UP, point((0.0, 0.0, 5e-13)), 4.0,
          diffuse=0.0, specular=0.0),
    _case("light at twice LIGHT_AT_POINT", 4, ORIGIN, UP, UP, point((0.0, 0.0, 2e-12)), 4.0,
          diffuse=1.0, specular=1.0),            # lit: L = n = e, R·e = 1
    # 5. every normalisation is safe
    _case("Blinn, L + e = 0", 5, ORIGIN, UP, (0.0, 0.0, -1.0), point(UP), 4.0,
          diffuse=1.0, specular=0.0, model="BLINN"),   # h = normalise(0) = 0, n·h = 0
    _case("light 1e-6 away", 5, (0.25, -0.5, 1.0), UP, UP, point((0.25, -0.5, 1.000001)), 4.0,
          diffuse=1.0, specular=1.0),
    _case("light 1e15 away", 5, ORIGIN, UP, UP, point((0.0, 0.0, 1e15)), 4.0,
          diffuse=1.0, specular=1.0),
    _case("light 1e200 away", 5, ORIGIN, UP, UP, point((0.0, 0.0, 1e200)), 4.0,
          diffuse=1.0, specular=1.0,
          float64_only="1e200 is beyond float32 (3.4e38): a render cannot hold it"),
    # 6. a zero normal gets no diffuse or specular
    _case("zero normal", 6, ORIGIN, ORIGIN, UP, sun(UP), 4.0, diffuse=0.0, specular=0.0),
    _case("zero normal, p = 0", 6, ORIGIN, ORIGIN, UP, sun(UP), 0.0, diffuse=0.0,
          specular=0.0),
    # 7. finite for every finite input of sane magnitude
    _case("huge p at the mirror", 7, ORIGIN, UP, UP, sun(UP), 1e6, diffuse=1.0, specular=1.0),
    _case("huge p off the mirror", 7, ORIGIN, UP, UP, sun(SLANT), 1e6, diffuse=S,
          specular=0.0),                         # √½^1e6 underflows to 0, no NaN
]

RULES = sorted({c["rule"] for c in CASES})
