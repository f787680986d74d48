"""blender_phong.cost: the lighting evaluations and warm-render time the comparison sheets label
each mode with, held to docs/accuracy-vs-time.md (the measurement they must agree with)."""

import re
from pathlib import Path

import numpy as np
import pytest

from blender_phong import cost

DOC = (Path(__file__).resolve().parents[1] / "docs" / "accuracy-vs-time.md").read_text(
    encoding="utf-8")
WORDS = {"two": 2, "three": 3, "four": 4, "five": 5}


def _cells():
    """The doc's 'Every cell' rows: (config, mode, p, triangles, evaluations)."""
    rows = []
    for line in DOC.splitlines():
        m = re.match(r"\| (evaluator|nodes/cycles|osl/cycles|nodes/eevee) \| (flat|gouraud|"
                     r"phong) \| (\d+) \| (\d+) \|.*\| (\d+) \| [^|]+ \|$", line)
        if m:
            rows.append((m[1], m[2], int(m[3]), int(m[4]), int(m[5])))
    return rows


def test_the_cost_model_gives_the_docs_evaluations_for_every_cell():
    rows = _cells()
    assert len(rows) == 4 * 3 * 2 * 7     # configurations × modes × exponents × levels
    # a cell's covered pixels: its configuration's Phong count at the same p and triangles
    pixels = {(c, p, t): n for c, mode, p, t, n in rows if mode == "phong"}
    for config, mode, p, tris, n in rows:
        backend = "osl" if config.startswith("osl") else "nodes"
        got = cost.lighting_evaluations(mode, tris, pixels[config, p, tris], backend)
        assert got == n, (config, mode, p, tris)


def test_the_labels_time_warm_renders_as_the_doc_measures():
    m = re.search(r"rendered once to warm up \(shader compilation lands there\), then rendered "
                  r"(\w+) more times; the \*\*median\*\* of those", DOC.replace("\n  ", " "))
    assert m, "accuracy-vs-time.md no longer says how render times are measured"
    assert WORDS[m[1]] == cost.WARM_RENDERS


def test_mode_label_says_what_it_counts_and_what_was_timed():
    lines = cost.mode_label("Gouraud", "GOURAUD", 120, 30712, [0.2, 0.11, 0.1])
    assert lines == ("Gouraud", "360 lighting evaluations", "0.11 s: median of 3 warm renders")
    assert cost.mode_label("Phong", "phong", 120, 30712, [0.1])[1] == \
        "30,712 lighting evaluations"
    assert cost.lighting_evaluations("gouraud", 120, 30712, "osl") == 3 * 30712
    with pytest.raises(ValueError):
        cost.median_seconds([])
    with pytest.raises(ValueError):
        cost.lighting_evaluations("toon", 1, 1)


def test_covered_pixels_counts_what_is_not_the_black_world():
    rgb = np.zeros((4, 5, 3))
    rgb[1, 2, 0] = 0.3
    rgb[3, 4] = 1e-9
    assert cost.covered_pixels(rgb) == 2
