"""The heat-map's legend: its labels drawn by a library (OpenImageIO's render_text, else
matplotlib), and a legend without labels where neither draws text (Blender's own Python)."""

from __future__ import annotations

import numpy as np
import pytest

from blender_phong import heatmap


def _legend(tol, width=50, height=40):
    maker = heatmap.Heatmap(width, height, tol)
    return maker, maker.legend


def test_the_labels_are_drawn_beside_the_bar_by_a_library():
    heatmap.text_mask.cache_clear()
    mask = heatmap.text_mask("1e-4 tol")
    assert mask is not None and mask.dtype == np.float32
    # a line of digits about TEXT_PX high, wider than it is high, with ink and background
    assert heatmap.TEXT_PX - 2 <= mask.shape[0] <= 2 * heatmap.TEXT_PX
    assert mask.shape[1] > 3 * mask.shape[0]
    assert mask.max() == pytest.approx(1.0, abs=0.05) and mask.min() == 0.0
    # longer text is wider
    assert heatmap.text_width("1e-4 tol") > heatmap.text_width("1e-4")
    maker, legend = _legend(1e-4)
    text = legend[:, 8 + 22:]            # right of the bar and its ticks
    assert (text.max(axis=2) > 200).sum() > 50   # white ink of the labels


def test_matplotlib_draws_the_labels_where_openimageio_cannot(monkeypatch):
    pytest.importorskip("matplotlib")
    heatmap.text_mask.cache_clear()
    monkeypatch.setattr(heatmap, "_oiio_text", lambda text: None)
    try:
        mask = heatmap.text_mask("1e-2")
        assert mask is not None and mask.shape[1] > mask.shape[0] > 4
    finally:
        heatmap.text_mask.cache_clear()


def test_without_a_text_library_the_labels_are_drawn_in_glyphs(monkeypatch):
    """Blender's own Python (the Verify button's) has neither FreeType in its OpenImageIO nor
    matplotlib: the legend's labels are drawn in the 3×5 glyphs, pixel for pixel as written."""
    heatmap.text_mask.cache_clear()
    monkeypatch.setattr(heatmap, "_oiio_text", lambda text: None)
    monkeypatch.setattr(heatmap, "_matplotlib_text", lambda text: None)
    try:
        mask = heatmap.text_mask("1e-4")
        assert mask is not None and mask.shape == (10, 4 * 4 * 2 - 2)
        # "1" (2, 6, 2, 2, 7) at 2x: its top row lights only the middle column
        assert mask[0:2, 0:2].max() == 0 and mask[0:2, 2:4].min() == 1
        assert mask[8:10, 0:6].min() == 1                    # ... and its foot is three wide
        maker, legend = _legend(1e-4)
        background = np.round(0.1 * 255)
        text = legend[:, 8 + 22:]
        assert (text != background).any()                    # the labels are there
        colours = {tuple(c) for c in legend[:, 8 + 4]}
        assert {(255, 0, 0), (255, 255, 255), (255, 0, 255)} <= colours
        assert heatmap.text_mask("1e-4 \u00b5") is None      # a character with no glyph
    finally:
        heatmap.text_mask.cache_clear()


@pytest.mark.parametrize("tol", [1e-4, 2e-3, 3.7e-5])
def test_the_rows_are_every_pixel_through_the_colour_map(tol):
    """Heatmap.rows skips the logarithm where an error is a decade below the bar's bottom:
    the colours are still those of colormap(error_scale(error)) with the marks, pixel for
    pixel (errors around that decade, zeros, NaN and inf, both sides of the tolerance)."""
    from blender_phong.judgement import judge

    rng = np.random.default_rng(5)
    h, w = 30, 40
    floor = 10.0 ** (np.log10(tol) - heatmap.DECADES - 1)
    errors = np.concatenate([[0.0, floor, np.nextafter(floor, 0), np.nextafter(floor, 1),
                              tol, np.nextafter(tol, 1)],
                             floor * 10.0 ** rng.uniform(-2, 6, h * w - 6)])
    reference = rng.random((h, w, 3))
    render = reference.copy()
    render[..., 1] += errors.reshape(h, w)
    render[3, 4, 0], render[5, 6, 2] = np.nan, np.inf
    # a few pixels beyond the tolerance match a second candidate (their own colour)
    pixel = np.flatnonzero(errors > 2 * tol)[:5]
    colour = render.reshape(-1, 3)[pixel]
    j = judge(render, reference, pixel, colour, colour)
    best = j.best
    finite = np.isfinite(best)
    want = heatmap.colormap(heatmap.error_scale(np.where(finite, best, 0.0), tol))
    want[j.second(tol)] = heatmap.SECOND_COLOUR
    assert j.second(tol).sum() == 5
    want[finite & (best > tol)] = heatmap.FAILED_COLOUR
    want[~finite] = heatmap.NONFINITE_COLOUR
    maker = heatmap.Heatmap(w, h, tol)
    k = maker.k
    want = np.repeat(np.repeat(want, k, axis=0), k, axis=1)
    got = maker.rows(j)[:, :w * k]
    assert np.array_equal(got, heatmap._display(want))
    assert (j.best <= floor).sum() > 3 and (j.best > floor).sum() > h * w // 2
