"""README's "What is checked" table: every variant, on every engine it supports, renders the demo
scene (a
low-poly smooth UV sphere and a non-uniformly scaled ico sphere, one point and one sun light)
through the real CLI, and the evaluator verifies it: every pixel within the engine's tolerance
(Cycles 1e-4, EEVEE 2e-3) of one of its candidates (docs/verdict.md), and the JSON result
carries the verdict the add-on shows (``summary``, ``rule``, ``second_candidate_pixels``)."""

import json
import subprocess
import sys

import pytest

from blender_phong.tolerances import CYCLES_MAX_ABS, EEVEE_MAX_ABS

pytestmark = [pytest.mark.slow, pytest.mark.blender]

VARIANTS = [(engine, backend, mode)
            for engine, backends in (("cycles", ("nodes", "osl")), ("eevee", ("nodes",)))
            for backend in backends for mode in ("flat", "gouraud", "phong")]


def cli(*args, timeout=600):
    proc = subprocess.run([sys.executable, "-m", "phong_cli", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout)
    return proc.returncode, proc.stdout, proc.stderr


@pytest.mark.parametrize("engine,backend,mode", VARIANTS, ids=["-".join(v) for v in VARIANTS])
def test_variant_renders_and_verifies(tmp_path, engine, backend, mode):
    out = tmp_path / "out"
    code, stdout, stderr = cli("render", "--demo", "sphere", "--mode", mode, "--backend",
                               backend, "--engine", engine, "--resolution", "240", "180",
                               "-o", out)
    assert code == 0, stderr[-3000:]
    code, stdout, stderr = cli("verify", out, "--json")
    doc = json.loads(stdout.strip().splitlines()[-1])
    tol = CYCLES_MAX_ABS if engine == "cycles" else EEVEE_MAX_ABS
    assert doc["tolerance"] == tol
    assert doc["nonfinite"] == 0
    assert doc["passed"] is True and doc["rule"] is None, doc["summary"]
    assert doc["summary"].startswith("PASS: "), doc["summary"]
    assert isinstance(doc["second_candidate_pixels"], int)
    assert doc["max_abs"] <= tol, doc
    assert doc["object_pixels"] > 5000, doc   # the scene really is on screen
    assert code == 0, stderr
