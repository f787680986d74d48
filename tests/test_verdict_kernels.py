"""The verdict's compiled kernels (``_verdict_kernels``, used when an evaluation ran on numba)
give the numpy judgement's verdict bit for bit: every metric of every layer, and the per-pixel
errors the heat-map is drawn from; and the report PNGs' bytes are the PNG writer's own.

Each case judges the same bands twice, once with the compiled judgement and once with it
turned off (``compare.compiled`` returning None: the numpy code, the definition), on renders
made from real evaluations of the verdict's edge-heavy scenes: small and large errors, pixels
that match only a second candidate, NaN and inf, a background that is not black, an AOV left
black, all as float32 views of a 4-channel band (as the render file's band reaches the
judgement).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import verdict_scenes

from blender_phong import compare, evaluate, judgement, metrics

pytest.importorskip("numba", reason="the optional accelerator (pip install numba) is absent")


def _render(band, rng, name="image", scale=3e-5):
    """A float32 (n, w, 3) view of an (n, w, 4) array: the band's ``name`` with noise, some
    pixels beyond 1e-4, second candidates' colours, NaN and inf."""
    ref = np.asarray(getattr(band, name), np.float64)
    n, w = ref.shape[:2]
    out = np.zeros((n, w, 4), np.float32)
    img = ref + rng.normal(0.0, scale, ref.shape)
    flat = img.reshape(-1, 3)
    cand = band.candidates
    if cand is not None and len(cand):
        pick = rng.random(len(cand)) < 0.5
        flat[cand.pixel[pick]] = np.asarray(getattr(cand, name))[pick]
    k = flat.shape[0]
    flat[rng.choice(k, size=max(1, k // 200), replace=False)] += 2e-3   # beyond tolerance
    flat[rng.choice(k, size=3, replace=False), 1] = np.nan
    flat[rng.choice(k, size=2, replace=False), 0] = np.inf
    out[..., :3] = img
    return out[..., :3]


def _judged(bands_of, renders, tol, monkeypatch, compiled):
    if not compiled:
        monkeypatch.setattr(compare, "compiled", lambda evaluation: None)
    seen = []

    def on_band(render, evaluation, j):
        seen.append((j.primary.copy(), j.best.copy(), j.row.copy(),
                     j.squared_errors(render), j.matched))

    items = [(renders[k][0], renders[k][1], b) for k, b in enumerate(bands_of)]
    m = compare.compare_bands(iter(items), tol, on_band=on_band)
    monkeypatch.undo()
    return m, seen


@pytest.mark.parametrize("name", ["grid", "overlap", "slivers"])
def test_compiled_judgement_is_numpys_bit_for_bit(name, monkeypatch):
    scene = verdict_scenes.scene(name, (96, 72), "phong")
    bands = list(evaluate.bands(scene, backend="numba"))
    assert bands[0].backend.name == "numba" and judgement.compiled(bands[0]) is not None
    rng = np.random.default_rng(7)
    renders = []
    for b in bands:
        aovs = {"diffuse": _render(b, rng, "diffuse"), "ambient": _render(b, rng, "ambient"),
                "specular": np.zeros(b.image.shape, np.float32)}
        renders.append((_render(b, rng), aovs))
    for tol in (1e-4, 1e-6, 1e-2):
        got, got_j = _judged(bands, renders, tol, monkeypatch, compiled=True)
        ref, ref_j = _judged(bands, renders, tol, monkeypatch, compiled=False)
        assert got.to_dict() == ref.to_dict()
        assert got.aov_lines() == ref.aov_lines() and got.unwritten_aovs == ["specular"]
        assert got.second_candidate_pixels > 0 and got.nonfinite > 0, got.summary()
        for a, b in zip(got_j, ref_j):
            for x, y in zip(a, b):
                assert x.dtype == y.dtype and np.array_equal(x, y, equal_nan=True)


def test_compare_of_a_whole_image_recounts_alike(monkeypatch):
    """compare(): one band whose per-pixel errors are kept for other tolerances."""
    scene = verdict_scenes.scene("torus", (80, 60), "gouraud")
    ev = evaluate.evaluate(scene, backend="numba")
    rng = np.random.default_rng(3)
    render = _render(ev, rng, scale=1e-4)
    got = compare.compare(render, ev, 1e-4)
    monkeypatch.setattr(compare, "compiled", lambda evaluation: None)
    ref = compare.compare(render, ev, 1e-4)
    assert got.to_dict() == ref.to_dict()
    for tol in (1e-5, 3e-4, 1e-1):
        assert got.counts(tol) == ref.counts(tol)


def test_a_nan_best_error_falls_back_to_numpys_rules():
    """A NaN error (a reference that is NaN where the render is finite) follows numpy's max
    and argmax rules: the compiled tally hands such a band to the numpy code."""
    from blender_phong import _verdict_kernels

    rng = np.random.default_rng(1)
    h, w = 9, 11
    reference = rng.random((h, w, 3))
    reference[4, 5, 2] = np.nan
    render = (reference + rng.normal(0, 1e-4, (h, w, 3))).astype(np.float32)
    render[4, 5] = 0.5
    coverage = rng.random((h, w)) < 0.6
    coverage[4, 5] = True
    ev = dataclasses.make_dataclass("Ev", ["edge", "row0"])(np.zeros((h, w), bool), 0)
    for kernels in (None, _verdict_kernels):
        j = judgement.judge(render, reference, kernels=kernels)
        assert np.isnan(j.best[4, 5])
    ref = metrics._partial(render, reference, coverage, 1e-4, ev, "image", None)
    got = metrics._partial(render, reference, coverage, 1e-4, ev, "image", None,
                           kernels=_verdict_kernels)
    for key in ref:
        if key != "arrays":
            assert repr(got[key]) == repr(ref[key]), key


@pytest.mark.parametrize("encode", [True, False])
def test_display_thresholds_give_every_byte_numpy_gives(encode):
    """A value's byte is the count of thresholds at or below it, for every float64 within
    4096 steps of each threshold (where a rounding could go either way, were the sRGB curve
    not monotone in float64) and for values spread over and beyond [0, 1]."""
    from blender_phong.srgb import display_bytes, display_thresholds

    t = display_thresholds(encode)
    assert t.shape == (255,) and np.all(np.diff(t) > 0) and 0 < t[0] and t[-1] <= 1
    bits = t.view(np.int64)[:, None] + np.arange(-4096, 4097)[None, :]
    near = bits.reshape(-1).view(np.float64)
    rng = np.random.default_rng(11)
    spread = np.concatenate([near, rng.uniform(-0.2, 1.2, 200_000), [0.0, -0.0, 1.0]])
    want = display_bytes(spread, encode)
    assert np.array_equal(np.searchsorted(t, spread, side="right"), want)


def test_compiled_display_bytes_are_the_png_writers():
    """The report's render and reference PNGs: the compiled bytes of float32 strided views and
    float64 images (NaN, ±inf, negatives, above 1) are ``srgb.display_bytes``'."""
    from blender_phong import _verdict_kernels
    from blender_phong.srgb import display_bytes, display_thresholds

    rng = np.random.default_rng(2)
    linear = rng.uniform(-0.1, 1.1, (64, 50, 3)) ** 2
    linear[0, 0] = (np.nan, np.inf, -np.inf)
    linear[1, 1] = (0.0031308, np.nextafter(0.0031308, 1), 1e-300)
    wide = np.zeros((64, 50, 4), np.float32)
    wide[..., :3] = linear
    for image in (linear, wide[..., :3]):
        out = np.empty(image.shape, np.uint8)
        _verdict_kernels.display_bytes(image, display_thresholds(), out)
        assert np.array_equal(out, display_bytes(image))
