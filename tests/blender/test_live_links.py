"""A saved study keeps working with Python auto-execution disabled, and follows the lights.

The probe saves the demo scene with the study applied, reopens it with
``use_scripts_auto_execute=False``, moves and recolours both lights, and renders; the evaluator
(which reads the *new* light positions and colours from the exported scene) must agree. That is
only possible if every live link is a driver Blender evaluates without Python.
"""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from blender_phong.scene import Scene
from phong_cli import blender_runner

pytestmark = [pytest.mark.slow, pytest.mark.blender]

VARIANTS = ["NODES:PHONG", "NODES:GOURAUD", "NODES:FLAT", "OSL:PHONG", "OSL:GOURAUD"]


def test_reopened_without_autoexec_the_study_follows_moved_lights(tmp_path):
    probe = Path(__file__).with_name("live_links_probe.py")
    proc = blender_runner.run_script(probe, [str(tmp_path), *VARIANTS], capture=True,
                                     timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    for variant in VARIANTS:
        info = report[variant]
        assert info["drivers"], variant                       # the lights are live-linked
        # SUM drivers, or simple expressions: both evaluated by Blender without Python
        assert all(d["type"] != "SCRIPTED" or d["simple"] for d in info["drivers"]), \
            info["drivers"]
        assert all(d["valid"] for d in info["drivers"]), info["drivers"]
        folder = tmp_path / variant.replace(":", "-")
        scene = Scene.load(folder / "scene.json")
        point = next(light for light in scene.lights if light.name == "Point")
        assert point.position.tolist() == pytest.approx([-2.5, -2.0, 2.5])
        proc = subprocess.run([sys.executable, "-m", "blender_phong.cli", "verify", str(folder),
                               "--json"], capture_output=True, text=True, timeout=300)
        doc = json.loads(proc.stdout.strip().splitlines()[-1])
        assert proc.returncode == 0, (variant, doc)
        assert doc["max_abs"] <= 1e-4
