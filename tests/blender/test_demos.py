"""Every classroom demo (demo_scenes/*.py) runs headless at a small resolution, both ways —
``blender-phong demo NAME -o DIR`` and the ``blender --background --python NAME.py -- --out
DIR`` command line — writes its labelled images at the size it reports, and its own
verification against the evaluator passes (exit 0, every check in demo.json passed).

Image sizes are read from the PNG header itself (bytes 16-24), not from the demo's record.
"""

from __future__ import annotations

import json
import struct
import subprocess
import sys
from pathlib import Path

import pytest

from phong_cli import blender_runner
from phong_cli.demos import demo_scripts

pytestmark = [pytest.mark.slow, pytest.mark.blender]

DEMOS = sorted(demo_scripts())
#: Small, for CI time: every pixel is judged (docs/verdict.md), so no size is too small.
RESOLUTION = (64, 48)
#: Every demo the issue asks for.
REQUIRED = {"triptych", "gouraud_miss", "exponent_sweep", "terms", "transform_chain",
            "normals_scale", "local_global", "tessellation"}


def png_size(path):
    with open(path, "rb") as f:
        head = f.read(24)
    assert head[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    return struct.unpack(">II", head[16:24])


def test_every_required_demo_exists():
    assert REQUIRED <= set(DEMOS), REQUIRED - set(DEMOS)


def _run(style, name, out):
    w, h = map(str, RESOLUTION)
    if style == "cli":
        cmd = [sys.executable, "-m", "phong_cli", "demo", name, "-o", str(out),
               "--resolution", w, h]
        return subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    script = demo_scripts()[name]
    # What `blender --background --python SCRIPT -- ...` puts in sys.argv.
    argv = ["--background", "--python", str(script), "--", "--out", str(out),
            "--resolution", w, h]
    return blender_runner.run_script(script, argv, capture=True, timeout=900)


@pytest.mark.parametrize("style", ["cli", "blender"])
@pytest.mark.parametrize("name", DEMOS)
def test_demo_runs_and_verifies(tmp_path, name, style):
    out = tmp_path / name
    proc = _run(style, name, out)
    assert proc.returncode == 0, (proc.stdout[-3000:], proc.stderr[-3000:])
    record = json.loads((out / "demo.json").read_text())
    assert record["demo"] == name and record["passed"] is True
    checks = record["checks"]
    verified = [c for c in checks if "max_abs" in c and "tolerance" in c]
    assert verified, "the demo verified no study render against the evaluator"
    for c in checks:
        assert c["passed"], c
    for c in verified:
        assert c["max_abs"] <= c["tolerance"] and c["summary"].startswith("PASS: "), c
        # The study render itself is the requested size.
        info = json.loads((Path(c["dir"]) / "render.json").read_text())
        assert info["resolution"] == list(RESOLUTION), info["resolution"]
    assert "verified (" in proc.stdout  # it says so in its output
    assert record["images"]
    for image in record["images"]:
        width, height = png_size(out / image["path"])
        assert (width, height) == (image["width"], image["height"])
        assert image["tile"] == list(RESOLUTION)
        # A grid of tiles with gaps and label bands: at least the tiles themselves.
        assert width >= image["columns"] * RESOLUTION[0]
        assert height >= image["rows"] * RESOLUTION[1]


def test_bad_resolution_is_one_line_and_exit_2(tmp_path):
    script = demo_scripts()["triptych"]
    proc = blender_runner.run_script(script, ["--out", str(tmp_path), "--resolution", "0", "5"],
                                     capture=True, timeout=300)
    assert proc.returncode == 2
    lines = [s for s in proc.stderr.strip().splitlines() if s.strip()]
    assert len(lines) == 1 and "--resolution" in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr


def test_slides_and_no_labels(tmp_path):
    """--slides renders at twice the demo's default size with larger labels; --no-labels
    leaves every text band off the sheet (so the sheet is the tiles and their gaps)."""
    cmd = [sys.executable, "-m", "phong_cli", "demo", "terms"]
    plain = subprocess.run(cmd + ["-o", str(tmp_path / "plain"), "--resolution", "48", "48",
                                  "--no-labels"], capture_output=True, text=True, timeout=900)
    assert plain.returncode == 0, plain.stderr[-2000:]
    (image,) = json.loads((tmp_path / "plain" / "demo.json").read_text())["images"]
    assert (image["width"], image["height"]) == (8 + 4 * (48 + 8), 8 + 48 + 8)
    slides = subprocess.run(cmd + ["-o", str(tmp_path / "slides"), "--slides"],
                            capture_output=True, text=True, timeout=900)
    assert slides.returncode == 0, slides.stderr[-2000:]
    (image,) = json.loads((tmp_path / "slides" / "demo.json").read_text())["images"]
    assert image["tile"] == [480, 480]        # the terms demo's 240 × 240, twice
    # two label lines of at least 24 px each above the tiles, and a title band
    assert image["height"] - (8 + 480 + 8) >= 2 * 24 + 24
