"""Every classroom demo in the real Blender, as the README says to run it:
``blender --background --python demo_scenes/NAME.py -- --out DIR`` (small resolution), with the
installed extension. Only the demo scripts are copied for this (no add-on or evaluator beside
them), so the add-on and the evaluator the demos use are the extension's. Each demo verifies its
own renders against the evaluator: exit 0, no traceback, every check in demo.json passed."""

import json
import shutil
import struct

import pytest
from conftest import REPO, keep

pytestmark = [pytest.mark.real_blender, pytest.mark.slow]

DEMOS = sorted(p.stem for p in (REPO / "demo_scenes").glob("*.py") if not p.name.startswith("_"))
RESOLUTION = (160, 120)


def png_size(path):
    with open(path, "rb") as f:
        head = f.read(24)
    assert head[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    return struct.unpack(">II", head[16:24])


@pytest.fixture(scope="module")
def demo_dir(real):
    """demo_scenes/ alone, away from the project copy."""
    folder = real.folder("demos-only")
    shutil.copytree(REPO / "demo_scenes", folder / "demo_scenes",
                    ignore=shutil.ignore_patterns("__pycache__"))
    return folder / "demo_scenes"


def test_all_eight_demos_are_here():
    assert len(DEMOS) == 8, DEMOS


@pytest.mark.parametrize("name", DEMOS)
def test_demo_runs_and_verifies_in_the_real_blender(real, demo_dir, name):
    out = real.folder(f"demo-{name}")
    w, h = map(str, RESOLUTION)
    proc = real.blender(["--background", "--python", real.path(demo_dir / f"{name}.py"), "--",
                         "--out", real.path(out), "--resolution", w, h], timeout=900)
    both = proc.stdout + proc.stderr
    assert proc.returncode == 0, (proc.stdout[-3000:], proc.stderr[-3000:])
    assert "Traceback" not in both, both[-3000:]
    # Readable: Cycles' per-render progress lines stay out of the demo's output.
    assert "Fra:" not in proc.stdout, proc.stdout[-2000:]
    record = json.loads((out / "demo.json").read_text())
    assert record["demo"] == name and record["passed"] is True, record
    assert record["blender"].startswith(real.version), record["blender"]
    verified = [c for c in record["checks"] if "max_abs" in c and "tolerance" in c]
    assert verified, "the demo verified no study render against the evaluator"
    for check in record["checks"]:
        assert check["passed"], check
    for check in verified:
        assert check["max_abs"] <= check["tolerance"], check
    assert record["images"]
    for image in record["images"]:
        assert png_size(out / image["path"]) == (image["width"], image["height"])
        assert image["tile"] == list(RESOLUTION)
    keep(out / record["images"][0]["path"], f"demo-{name}.png")
