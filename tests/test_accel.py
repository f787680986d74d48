"""The compiled kernels (``backend.NumbaBackend``) give the numpy backend's evaluation.

docs/performance.md ("Against the goals"): an accelerator may ship only if it gives "bit for bit
the same or within 1e-12"
results as numpy. Each scene below is evaluated twice in one process, once with
``backend="numpy"`` (the reference: the numpy code the rest of the suite checks against
closed forms and a long-double ray caster) and once with ``backend="numba"``, and every output
is compared:
the ids and candidate sets exactly, the colours and terms to 1e-12 (relative above 1).
The scenes are the whole hard-case catalogue in every mode, the verdict's edge-heavy scenes, an
orthographic camera, spot lights with attenuation, the Blinn model, several materials, and an
anti-aliased render; then the formula alone at random and extreme inputs.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
import verdict_scenes
from hard_cases import catalogue
from hypothesis import given, settings
from hypothesis import strategies as st

from blender_phong import backend as backends
from blender_phong import lighting
from blender_phong.evaluate import TERM_NAMES, evaluate
from blender_phong.scene import Light

pytest.importorskip("numba", reason="the optional accelerator (pip install numba) is absent")

#: The bound for an accelerator against the numpy path (relative above 1): docs/performance.md,
#: "Against the goals".
AGREE = 1e-12


def _both(scene):
    ref, got = evaluate(scene, backend="numpy"), evaluate(scene, backend="numba")
    assert (ref.backend.name, got.backend.name) == ("numpy", "numba"), got.evaluator
    return ref, got


def _close(a, b, what):
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape, what
    assert np.array_equal(np.isfinite(a), np.isfinite(b)), what
    fin = np.isfinite(a)
    err = np.abs(a[fin] - b[fin]) / np.maximum(1.0, np.abs(a[fin]))
    assert err.size == 0 or err.max() <= AGREE, f"{what}: {err.max():.3g} > {AGREE}"


def _order(c):
    return np.lexsort((c.kind, c.triangle, c.pixel))


def assert_same_evaluation(ref, got):
    for name in TERM_NAMES:
        _close(getattr(ref, name), getattr(got, name), name)
    for name in ("coverage", "edge", "triangle", "object", "ambiguous"):
        np.testing.assert_array_equal(getattr(ref, name), getattr(got, name), err_msg=name)
    rc, gc = ref.candidates, got.candidates
    assert len(rc) == len(gc), "candidate count"
    ro, go = _order(rc), _order(gc)
    for name in ("pixel", "triangle", "kind"):
        np.testing.assert_array_equal(getattr(rc, name)[ro], getattr(gc, name)[go],
                                      err_msg=f"candidates.{name}")
    for name in TERM_NAMES:
        _close(getattr(rc, name)[ro], getattr(gc, name)[go], f"candidates.{name}")
        lo_r, hi_r = rc.bounds(name)
        lo_g, hi_g = gc.bounds(name)
        _close(lo_r[ro], lo_g[go], f"candidates.low {name}")
        _close(hi_r[ro], hi_g[go], f"candidates.high {name}")
    assert ref.evaluations == got.evaluations


@pytest.mark.parametrize("mode", catalogue.MODES)
@pytest.mark.parametrize("case", catalogue.CASES, ids=lambda c: c.name)
def test_hard_cases_agree(case, mode):
    assert_same_evaluation(*_both(case.scene(mode)))


@pytest.mark.parametrize("mode", verdict_scenes.MODES)
@pytest.mark.parametrize("name", verdict_scenes.NAMES)
def test_edge_heavy_scenes_agree(name, mode):
    assert_same_evaluation(*_both(verdict_scenes.scene(name, (64, 48), mode)))


@pytest.mark.parametrize("mode", verdict_scenes.MODES)
@pytest.mark.parametrize("variant", verdict_scenes.VARIETY)
def test_lights_models_cameras_agree(variant, mode):
    assert_same_evaluation(*_both(verdict_scenes.variety(mode, variant)))


_finite = st.floats(-1e6, 1e6, allow_nan=False)
_huge = st.sampled_from([1e-160, 1e-150, 1e145, 1e149, -1e149, 3e-155])


@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_formula_agrees_at_random_and_extreme_inputs(data):
    k = data.draw(st.integers(1, 24))
    vec = st.tuples(st.one_of(_finite, _huge), st.one_of(_finite, _huge),
                    st.one_of(_finite, _huge))
    points = np.array(data.draw(st.lists(vec, min_size=k, max_size=k)))
    n = lighting.normalize(np.array(data.draw(st.lists(vec, min_size=k, max_size=k))))
    e = lighting.normalize(np.array(data.draw(st.lists(vec, min_size=k, max_size=k))))
    def light(i):
        kind = data.draw(st.sampled_from(["POINT", "SUN", "SPOT"]))
        falloff = None if kind == "SUN" else data.draw(
            st.sampled_from([None, (1.0, 0.5, 0.25), (2.0, 0.0, 0.0)]))
        M = data.draw(st.sampled_from([np.eye(4), np.diag([1.0, -1.0, -1.0, 1.0]),
                                       [[0, 0, 1, 3], [0, 1, 0, -2], [-1, 0, 0, 5],
                                        [0, 0, 0, 1]]]))
        return Light(name=f"L{i}", type=kind, matrix_world=np.array(M, float),
                     intensity=data.draw(st.floats(0.0, 10.0)), spot_size=1.0,
                     spot_blend=data.draw(st.floats(0.0, 1.0)), attenuation=falloff)

    lights = lighting.pack_lights([light(i) for i in range(data.draw(st.integers(1, 4)))])
    p = data.draw(st.sampled_from([0.0, 0.5, 1.0, 32.0, 1000.0]))
    blinn = data.draw(st.booleans())
    k_a, k_d, k_s = (np.array(data.draw(st.tuples(*[st.floats(0.0, 1.0)] * 3)))
                     for _ in range(3))
    got = {path: backends.choose(path).shade(points, n, e, k_a, k_d, k_s, p, blinn, lights)
           for path in ("numpy", "numba")}
    for name in ("ambient", "diffuse", "specular"):
        _close(getattr(got["numpy"], name), getattr(got["numba"], name), name)


def test_the_choice_and_the_report():
    """``backend.choose``: $PHONG_STUDY_ACCEL=numpy selects the numpy backend and says so;
    "auto" (the default) loads numba only for a large evaluation; "numba" always; an explicit
    ``backend=`` wins over the environment (each in a fresh process: nothing compiled or
    imported yet)."""
    code = ("import sys; from blender_phong import backend as b;"
            "arg = None if sys.argv[1] == '-' else sys.argv[1];"
            "c = b.choose(arg, *map(int, sys.argv[2:]));"
            "print(c.name, '|', c.description, '|', 'numba' in sys.modules)")

    def run(value, arg, *work):
        env = {k: v for k, v in os.environ.items() if k != "PHONG_STUDY_ACCEL"}
        if value is not None:
            env["PHONG_STUDY_ACCEL"] = value
        return subprocess.run([sys.executable, "-c", code, arg, *map(str, work)],
                              capture_output=True, text=True, env=env, check=True).stdout.strip()

    assert run(None, "-", 320 * 240, 2000) == \
        "numpy | numpy (auto: numba is loaded only for large evaluations) | False"
    assert run(None, "-", 1920 * 1080, 100_000).startswith("numba | numba ")
    work = backends.AUTO_WORK // backends.TRIANGLE_WORK
    assert run("auto", "-", 0, work).startswith("numba | numba ")
    assert run("auto", "-", 0, work - 1).startswith("numpy | numpy (auto")
    assert run("numba", "-", 1, 1).startswith("numba | numba ")
    assert run("numpy", "-", 1920 * 1080, 100_000) == \
        "numpy | numpy ($PHONG_STUDY_ACCEL=numpy) | False"
    assert run("numpy", "numba", 1, 1).startswith("numba | numba ")
    assert run("numba", "numpy", 1920 * 1080, 100_000) == "numpy | numpy (backend=numpy) | False"
    with pytest.raises(ValueError, match="backend: expected one of auto, numpy, numba"):
        backends.choose("cuda")


def test_no_evaluation_inherits_an_earlier_ones_backend(monkeypatch):
    """The choice is per evaluation: after a large one ran on numba in auto mode, a small one
    in the same process runs on numpy again (before, loading numba switched every later call
    of the process to the kernels)."""
    from blender_phong import demo

    large, small = demo.build("ellipsoid", (160, 120)), demo.build("ellipsoid", (16, 12))
    triangles = sum(len(ob.triangles) for ob in large.objects)
    monkeypatch.delenv("PHONG_STUDY_ACCEL", raising=False)
    monkeypatch.setattr(backends, "AUTO_WORK", 160 * 120 + backends.TRIANGLE_WORK * triangles)
    large, small = evaluate(large), evaluate(small)
    assert large.backend.name == "numba", large.evaluator
    assert small.evaluator == "numpy (auto: numba is loaded only for large evaluations)"


@pytest.mark.parametrize("raise_, reason", [
    # numba refusing the numpy it finds (a Blender bundling a numpy newer than numba supports)
    ('ImportError("Numba needs NumPy 2.5 or less. Got NumPy 2.6.")',
     "numpy (numba does not import here: Numba needs NumPy 2.5 or less. Got NumPy 2.6.)"),
    # llvmlite's shared library not loading (an older system library than its wheel needs)
    ('OSError("libllvmlite.so: cannot open shared object file")',
     "numpy (numba does not load here: libllvmlite.so: cannot open shared object file)"),
])
def test_a_numba_that_does_not_load_falls_back_to_numpy_and_says_why(tmp_path, raise_, reason):
    """Inside Blender the kernels come from the extension's platform zip: where they cannot
    load, the evaluation still runs (the numpy path) and the report says why, never a
    traceback. A stand-in numba package first on the path raises as the real one would."""
    (tmp_path / "numba").mkdir()
    (tmp_path / "numba" / "__init__.py").write_text(f"raise {raise_}\n")
    code = ("from blender_phong import demo, evaluate\n"
            "ev = evaluate.evaluate(demo.build('ellipsoid', (32, 24)))\n"
            "print(ev.backend.name == 'numba', bool(ev.coverage.any()), ev.evaluator)")
    env = dict(os.environ, PHONG_STUDY_ACCEL="numba",
               PYTHONPATH=os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == f"False True {reason}"


def test_more_depth_ties_than_the_compiled_sweeps_first_guess():
    # two copies of one sphere in one place: every covered pixel's robust hit ties in depth
    # with the other copy's, far more DEPTH rows in the one strip than the first guess of
    # _kernels.raster_strip (1024 here), so it sweeps the ties again with room for all
    from blender_phong import meshgen
    from blender_phong.demo import trs
    from blender_phong.evaluate import DEPTH

    mesh = meshgen.uv_sphere(24, 12, radius=1.2)
    scene = verdict_scenes._scene(
        (64, 48), (0.3, -5.0, 1.0), (0.0, 0.0, 0.0),
        [verdict_scenes._material("Twin", (0.3, 0.6, 0.8))],
        [verdict_scenes._object(name, mesh, trs((0.0, 0.0, 0.0))) for name in ("A", "B")])
    ref, got = _both(scene)
    assert int(np.sum(ref.candidates.kind == DEPTH)) > 1024
    assert_same_evaluation(ref, got)
