"""The evaluator's results are bit for bit those of the code before the backend object existed:
every hard case in every mode (90), the verdict's edge-heavy scenes (18) and the spot-light,
Blinn, orthographic and anti-aliased variety (12), on the numpy and on the numba backend,
against the fingerprints recorded from main's code at 7c0207c (``tests/hard_cases/
fingerprint.py``: SHA-256 of every image, term, id, mask, candidate and count), each backend
against its own record, in each venv's environment (Python 3.11 + numpy 1.26, Python 3.13 +
numpy 2.5: numpy 2 rounds some operations differently, so bits compare within one).
"""

from __future__ import annotations

import json

import pytest
from hard_cases import fingerprint

from blender_phong.evaluate import evaluate

STORE = json.loads(fingerprint.STORE.read_text())
RECORDED = STORE.get(fingerprint.environment(), {})
CASES = list(fingerprint.cases())


def test_the_record_covers_every_case_on_both_backends_in_this_environment():
    # the suite's two venvs each have a record: a new numpy or Python needs one (recorded from
    # the code before the change, as fingerprint.py's docstring says), not a skip
    assert RECORDED, (fingerprint.environment(), sorted(STORE))
    assert len(CASES) == 90 + 18 + 12
    for name in ("numpy", "numba"):
        assert sorted(RECORDED[name]) == sorted(key for key, _ in CASES)


@pytest.mark.parametrize("key, scene", CASES, ids=[key for key, _ in CASES])
def test_the_evaluation_is_the_recorded_one_bit_for_bit(key, scene, backend):
    got = fingerprint.fingerprint(evaluate(scene, backend=backend))
    if not RECORDED:
        pytest.fail(f"no fingerprints recorded for {fingerprint.environment()}")
    want = RECORDED[backend.name][key]
    assert [k for k in want if got[k] != want[k]] == []


def test_a_changed_bit_changes_the_fingerprint():
    key, scene = CASES[0]
    ev = evaluate(scene, backend="numpy")
    before = fingerprint.fingerprint(ev)
    ev.specular.reshape(-1)[ev.coverage.reshape(-1).argmax() * 3] += 2.0 ** -52
    after = fingerprint.fingerprint(ev)
    assert [k for k in before if before[k] != after[k]] == ["specular"]
