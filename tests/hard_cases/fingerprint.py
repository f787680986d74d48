"""Fingerprints of the hard cases' evaluations, to show a refactor changes no bit.

``fingerprint(evaluation)`` hashes (SHA-256) every output of an evaluation: the images and terms,
the ids and masks, the candidates (sorted by pixel, triangle and kind, so an order of rows that
does not matter does not count) with their ranges, and the lighting-evaluation counts.
``tests/hard_cases/fingerprints.json`` holds the fingerprint of every case in every mode (and of
the verdict's scenes, see :func:`cases`), on the numpy and on the numba backend, per
:func:`environment` (each venv's), recorded from main's code at 7c0207c, before the backend
object existed (that tree's ``blender_phong`` first
on ``$PYTHONPATH``, then ``python tests/hard_cases/fingerprint.py numpy`` and ``… numba``, each
in a fresh process with ``$PHONG_STUDY_ACCEL`` set); ``tests/test_backends.py`` checks the code
of now against it.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np

STORE = Path(__file__).with_name("fingerprints.json")
TERMS = ("image", "ambient", "diffuse", "specular")


def _digest(*arrays):
    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(str((a.dtype.str, a.shape)).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def fingerprint(ev):
    """{name: sha256 hex} of every output of an evaluation (see the module's docstring)."""
    out = {name: _digest(getattr(ev, name)) for name in TERMS}
    out["ids"] = _digest(ev.triangle, ev.object, ev.coverage, ev.edge, ev.ambiguous)
    c = ev.candidates
    order = np.lexsort((c.kind, c.triangle, c.pixel))
    out["candidate_ids"] = _digest(c.pixel[order], c.triangle[order],
                                   np.asarray(c.kind, np.int64)[order])
    out["candidate_colours"] = _digest(*(getattr(c, name)[order] for name in TERMS))
    out["candidate_ranges"] = _digest(*(b[order] for name in TERMS for b in c.bounds(name)))
    out["evaluations"] = hashlib.sha256(
        json.dumps(ev.evaluations, sort_keys=True).encode()).hexdigest()
    return out


def cases():
    """(key, scene) for every hard case in every mode, then the verdict's edge-heavy scenes
    and ``verdict_scenes.variety`` (spot lights with attenuation, Blinn, an orthographic
    camera, 4 samples per pixel) in every mode."""
    import verdict_scenes

    from hard_cases import catalogue

    for case in catalogue.CASES:
        for mode in catalogue.MODES:
            yield f"{case.name}/{mode}", case.scene(mode)
    for mode in verdict_scenes.MODES:
        for name in verdict_scenes.NAMES:
            yield f"verdict-{name}/{mode}", verdict_scenes.scene(name, (64, 48), mode)
        for variant in verdict_scenes.VARIETY:
            yield f"variety-{variant}/{mode}", verdict_scenes.variety(mode, variant)


def environment():
    """The record's key: the Python and numpy versions (numpy 1 and 2 round some operations
    differently, so bits are compared within one environment: before and after a change)."""
    return f"python {sys.version_info[0]}.{sys.version_info[1]}, numpy {np.__version__}"


def record(backend):
    """Evaluate every case as ``$PHONG_STUDY_ACCEL`` says and store it under this
    :func:`environment` and ``backend``."""
    from blender_phong.evaluate import evaluate

    store = json.loads(STORE.read_text()) if STORE.exists() else {}
    store.setdefault(environment(), {})[backend] = {
        key: fingerprint(evaluate(scene)) for key, scene in cases()}
    STORE.write_text(json.dumps(store, indent=1, sort_keys=True) + "\n")


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).parent.parent))
    record(sys.argv[1])
