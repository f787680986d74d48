"""Every operator in the real Blender, called as a script calls it on a saved file:
``blender --background FILE.blend --python-expr ...`` (operator_checks.py), with the installed
extension. One Blender start runs them all in order, because they build on each other (Apply,
then renders of what Apply made, then Restore of it all); each test below checks one of them.

The Verify verdicts are checked once more here, outside Blender, by the evaluator of this
checkout (another Python, numpy and OpenImageIO): both must agree on every render."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import REPO, emitted, keep

pytestmark = [pytest.mark.real_blender, pytest.mark.slow]

HERE = Path(__file__).resolve().parent


@pytest.fixture(scope="module")
def scene_file(real):
    folder = real.folder("operators")
    blend = folder / "user_scene.blend"
    proc = real.blender(["--background", "--python", real.path(real.project / "tests" /
                         "real_blender" / "blender_scene.py"), "--", real.path(blend)])
    assert proc.returncode == 0 and blend.is_file(), proc.stderr[-3000:]
    return blend


@pytest.fixture(scope="module")
def checks(real, scene_file):
    out = scene_file.parent / "study"
    script = real.path(real.project / "tests" / "real_blender" / "operator_checks.py")
    proc = real.blender(["--background", real.path(scene_file), "--python-expr",
                         f"exec(open({script!r}).read())", "--", real.path(out)], timeout=1200)
    result = emitted(proc.stdout)
    assert proc.returncode == 0 and result is not None, (proc.stdout[-4000:],
                                                         proc.stderr[-4000:])
    result["_stderr"] = proc.stderr
    result["_out"] = out
    return result


def _errors(checks, name):
    return [err for _, err in checks["calls"][name] if err is not None]


def test_refusals_are_one_clear_message_each(checks):
    (res, err), = checks["calls"]["set_mode"][:1]
    assert res is None and "select objects and click Apply Study" in err, err
    res, err = checks["calls"]["apply_study"][0]
    assert res is None and "No object selected" in err, err
    res, err = checks["calls"]["verify"][0]
    assert res is None and err, err
    for name in checks["calls"]:
        for err in _errors(checks, name):
            # One report per refusal (several refused objects: several reports), each one line.
            lines = err.strip().splitlines()
            assert "Traceback" not in err and lines, err
            assert all(line.startswith("Error: ") for line in lines), err
    assert "Traceback" not in checks["_stderr"], checks["_stderr"][-3000:]


def test_apply_and_set_mode(checks):
    assert checks["calls"]["apply_study"][1] == [["FINISHED"], None]
    assert checks["after_apply"]["modes"] == ["PHONG"]
    # Clay, Blue and Gold: Green is hidden under the object-level Gold in the box's slot 2
    assert len(checks["after_apply"]["study_materials"]) == 3
    assert checks["calls"]["set_mode"][1] == [["FINISHED"], None]
    assert checks["after_set_mode"] == ["FLAT"]


def test_render_study_writes_the_render_and_the_scene_files(checks):
    assert checks["calls"]["render_study"][0] == [["FINISHED"], None]
    assert {"render.exr", "scene.json", "scene.npz", "render.json"} <= set(
        checks["render_files"]), checks["render_files"]
    assert checks["render_time"] > 0
    info = json.loads((checks["_out"] / "render" / "render.json").read_text())
    assert info["resolution"] == [160, 120] and info["blender"].startswith("5.")


def test_render_comparison_writes_three_labelled_tiles_and_keeps_the_modes(checks, real):
    assert checks["calls"]["render_comparison"][0] == [["FINISHED"], None]
    path = real.rb.host(checks["comparison"])
    with open(path, "rb") as f:
        head = f.read(24)
    width = int.from_bytes(head[16:20], "big")
    assert head[:8] == b"\x89PNG\r\n\x1a\n" and width == 8 + 3 * (160 + 8)
    assert checks["modes_after_comparison"] == ["FLAT"]
    keep(path, "operator-comparison.png")


@pytest.mark.parametrize("run", ["verify_cycles", "verify_cycles_phong", "verify_eevee"])
def test_verify_passes_and_the_panel_says_why(checks, run):
    panel = checks[run]
    assert panel["has"] and panel["passed"], panel
    assert panel["summary"].startswith("PASS"), panel["summary"]
    tol = 2e-3 if run == "verify_eevee" else 1e-4
    assert 0 <= panel["max"] <= tol and panel["share"] == 1.0, panel
    assert panel["time"] > 0 and panel["report"].endswith("report.json")


def test_verify_verdicts_agree_with_this_checkouts_evaluator(checks, real, tmp_path):
    """The same render and scene files judged by the host's evaluator (PyPI numpy and
    OpenImageIO instead of Debian's): the same verdict and the same max error."""
    study = checks["_out"] / "verify"
    proc = subprocess.run([sys.executable, "-m", "blender_phong.cli", "verify", str(study),
                           "--json", "--report", str(tmp_path)], cwd=REPO, capture_output=True,
                          text=True, timeout=600)
    doc = json.loads(proc.stdout.strip().splitlines()[-1])
    blender_side = json.loads(real.rb.host(checks["verify_eevee"]["report"]).read_text())
    assert proc.returncode == 0 and doc["passed"] is True
    assert doc["max_abs"] == pytest.approx(blender_side["max_abs"], abs=1e-9)
    assert doc["compared_pixels"] == blender_side["compared_pixels"]


def test_osl_is_refused_with_the_reason_where_this_blender_has_none(checks):
    res, err = checks["calls"]["render_study"][1]
    if checks["osl_build"]:
        pytest.skip("this Blender has OSL")
    assert res is None and "without OSL" in err and "Nodes" in err, err


def test_restore_puts_back_exactly_what_was_there(checks):
    assert checks["calls"]["restore"] == [[["FINISHED"], None]]
    assert checks["restored_exactly"], _diff(checks["before"], checks["after"])


def _diff(a, b, path=""):
    if isinstance(a, dict) and isinstance(b, dict):
        return [d for k in sorted(set(a) | set(b))
                for d in _diff(a.get(k, "<missing>"), b.get(k, "<missing>"), f"{path}/{k}")]
    return [] if a == b else [f"{path}: {a!r} != {b!r}"]
