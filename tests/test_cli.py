"""The ``blender-phong`` CLI: exit codes 0 / 1 / 2, and one stderr line for every bad input.

The CLI runs in-process (``main(argv)`` with stdout/stderr captured), except for the tests that
run the installed console script in a subprocess, which also see anything written to the file
descriptors by C libraries (OpenEXR).
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from console import console_script
from study_scenes import study_scene

from blender_phong import cli, compare, imageio
from blender_phong.tolerances import CYCLES_MAX_ABS, EEVEE_MAX_ABS
from phong_cli import cli as command

pytest.importorskip("OpenImageIO")


def run(capsys, *argv):
    """(exit code, stdout, stderr) of ``blender-phong argv`` run in this process."""
    code = command.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def assert_bad_input(result, *fragments):
    """Exit 2 and exactly one stderr line ``blender-phong: error: ...`` naming the fragments."""
    code, _out, err = result
    assert code == 2, err
    assert "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("blender-phong: error: "), err
    assert "internal error" not in lines[0], err  # a bug is not bad input
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


@pytest.fixture
def study(tmp_path):
    """A study folder as `render` leaves it: scene.json + scene.npz and render.exr (here the
    evaluator's own image, so it must verify)."""
    from blender_phong.evaluate import evaluate

    out = tmp_path / "study"
    scene = study_scene()
    scene.save(out / "scene.json")
    ev = evaluate(scene)
    imageio.write_exr(out / "render.exr", ev.image, compare.evaluation_aovs(ev))
    return out


# ---------------------------------------------------------------------------------------------
# evaluate and compare: the good paths


def test_evaluate_then_compare_passes(capsys, tmp_path):
    study_scene().save(tmp_path / "scene.json")
    code, out, err = run(capsys, "evaluate", tmp_path / "scene.json", "-o", tmp_path / "ref.exr")
    assert code == 0, err
    assert err == ""  # no progress bar when stderr is not a terminal
    assert "wrote" in out and "160x120" in out
    ref = imageio.read_render(tmp_path / "ref.exr")
    assert set(ref.aovs) == {"ambient", "diffuse", "specular"}
    code, out, err = run(capsys, "compare", tmp_path / "ref.exr", tmp_path / "scene.json")
    assert code == 0, err
    assert out.startswith("PASS")


def test_evaluate_png_preview(capsys, tmp_path):
    study_scene().save(tmp_path / "scene.json")
    code, _, err = run(capsys, "evaluate", tmp_path / "scene.json", "-o", tmp_path / "a.png")
    assert code == 0, err
    assert imageio.read_render(tmp_path / "a.png").srgb_decoded


def test_compare_outside_tolerance_exits_1_and_writes_the_report(capsys, study, tmp_path):
    render = imageio.read_render(study / "render.exr")
    worse = render.rgb + 5e-4  # everywhere, background included
    imageio.write_exr(tmp_path / "worse.exr", worse)
    report = tmp_path / "report"
    code, out, err = run(capsys, "compare", tmp_path / "worse.exr", study / "scene.json",
                         "--report", report)
    assert code == 1, err
    assert out.startswith("FAIL")
    assert sorted(p.name for p in report.iterdir()) == [
        "diff.png", "reference.png", "render.png", "report.json"]
    doc = json.loads((report / "report.json").read_text())
    assert doc["passed"] is False
    assert doc["max_abs"] == pytest.approx(5e-4, rel=1e-3)
    # a wider tolerance passes the same render
    code, _, _ = run(capsys, "compare", tmp_path / "worse.exr", study / "scene.json",
                     "--tol", "1e-3")
    assert code == 0


def test_compare_json_is_one_line_with_the_keys_the_addon_reads(capsys, study, tmp_path):
    code, out, err = run(capsys, "compare", study / "render.exr", study / "scene.json", "--json",
                         "--report", tmp_path / "r")
    assert code == 0, err
    lines = out.strip().splitlines()
    assert len(lines) == 1
    doc = json.loads(lines[0])
    assert doc["passed"] is True and doc["tolerance"] == CYCLES_MAX_ABS
    assert {"max_abs", "share_within", "report_path"} <= set(doc)
    assert Path(doc["report_path"]).is_file()


@pytest.mark.parametrize("accel", ["numpy", "numba"])
def test_the_report_names_the_backend_that_evaluated(capsys, study, tmp_path, monkeypatch, accel):
    """The report's ``evaluator`` is the evaluation's own backend, chosen as
    $PHONG_STUDY_ACCEL says when the command runs (two commands in one process, each its own
    choice)."""
    if accel == "numba":
        pytest.importorskip("numba", reason="numba (the `fast` extra) is not installed")
    monkeypatch.setenv("PHONG_STUDY_ACCEL", accel)
    code, out, err = run(capsys, "compare", study / "render.exr", study / "scene.json", "--json",
                         "--report", tmp_path / "r")
    assert code == 0, err
    evaluator = json.loads(out.strip().splitlines()[-1])["evaluator"]
    want = "numpy ($PHONG_STUDY_ACCEL=numpy)" if accel == "numpy" else "numba "
    assert evaluator.startswith(want), evaluator


def test_compare_tolerance_defaults_from_the_engine(capsys, tmp_path):
    from blender_phong.evaluate import evaluate

    scene = study_scene(engine="eevee")
    scene.save(tmp_path / "scene.json")
    ev = evaluate(scene)
    imageio.write_exr(tmp_path / "r.exr", ev.image + 1e-3)  # inside EEVEE's, outside Cycles'
    code, out, _ = run(capsys, "compare", tmp_path / "r.exr", tmp_path / "scene.json", "--json")
    assert code == 0
    assert json.loads(out)["tolerance"] == EEVEE_MAX_ABS


def test_forced_progress_bar_goes_to_stderr(capsys, tmp_path):
    study_scene().save(tmp_path / "scene.json")
    code, out, err = run(capsys, "--progress", "evaluate", tmp_path / "scene.json", "-o",
                         tmp_path / "ref.exr")
    assert code == 0
    assert "evaluating [" in err and "100%" in err and err.endswith("\n")
    assert "[" not in out


# ---------------------------------------------------------------------------------------------
# verify


def test_verify_passes_and_writes_its_report(capsys, study):
    code, out, err = run(capsys, "verify", study)
    assert code == 0, err
    assert out.startswith("PASS")
    # what a person opens: the float reference EXR (24 MB at 1920x1080) only on request
    assert sorted(p.name for p in (study / "verify").iterdir()) == [
        "diff.png", "reference.png", "render.png", "report.json"]
    doc = json.loads((study / "verify" / "report.json").read_text())
    assert doc["engine"] == "cycles" and doc["tolerance"] == CYCLES_MAX_ABS
    assert doc["files"] == ["diff.png", "render.png", "reference.png", "report.json"]


def test_verify_writes_the_reference_exr_on_request(capsys, study):
    code, _, err = run(capsys, "verify", study, "--reference-exr")
    assert code == 0, err
    assert sorted(p.name for p in (study / "verify").iterdir()) == [
        "diff.png", "reference.exr", "reference.png", "render.png", "report.json"]
    doc = json.loads((study / "verify" / "report.json").read_text())
    assert doc["files"][-2:] == ["reference.exr", "report.json"]
    ref = imageio.read_render(study / "verify" / "reference.exr")
    assert set(ref.aovs) == {"ambient", "diffuse", "specular"}
    # the evaluator's image as float32: here the render itself (the study's render.exr is it)
    render = imageio.read_render(study / "render.exr")
    np.testing.assert_array_equal(ref.rgb, render.rgb)
    for name in ref.aovs:
        np.testing.assert_array_equal(ref.aovs[name], render.aovs[name])


def test_verify_includes_render_json(capsys, study):
    (study / "render.json").write_text(json.dumps({"seconds": 0.5, "engine": "CYCLES"}))
    code, out, _ = run(capsys, "verify", study, "--json")
    assert code == 0
    assert json.loads(out)["render_info"] == {"seconds": 0.5, "engine": "CYCLES"}


def test_verify_fails_with_exit_1(capsys, study):
    render = imageio.read_render(study / "render.exr")
    imageio.write_exr(study / "render.exr", render.rgb * 1.01)
    code, out, _ = run(capsys, "verify", study)
    assert code == 1
    assert (study / "verify" / "render.png").is_file()


# ---------------------------------------------------------------------------------------------
# bad input: exit 2, one line, no traceback


def test_missing_scene_file(capsys, tmp_path):
    line = assert_bad_input(run(capsys, "evaluate", tmp_path / "none.json", "-o",
                                tmp_path / "r.exr"), "none.json")
    assert "no such scene file" in line
    assert not (tmp_path / "r.exr").exists()


def test_missing_render_file(capsys, study):
    assert_bad_input(run(capsys, "compare", study / "nope.exr", study / "scene.json"),
                     "nope.exr", "no such image file")


def test_bad_json(capsys, study):
    (study / "scene.json").write_text('{"schema": "phong-study-scene",')
    assert_bad_input(run(capsys, "compare", study / "render.exr", study / "scene.json"),
                     "scene.json", "not valid JSON")


def test_newer_schema(capsys, study):
    doc = json.loads((study / "scene.json").read_text())
    doc["schema_version"] = 99
    (study / "scene.json").write_text(json.dumps(doc))
    assert_bad_input(run(capsys, "verify", study), "version 99", "reads version 1")


def test_npz_that_needs_pickle(capsys, study):
    with np.load(study / "scene.npz") as npz:
        arrays = {k: npz[k] for k in npz.files}
    arrays["objects.0.positions"] = np.array([object()] * 3, dtype=object)
    np.savez(study / "scene.npz", **arrays)
    assert_bad_input(run(capsys, "compare", study / "render.exr", study / "scene.json"),
                     "scene.npz", "pickle")


@pytest.mark.parametrize("keep", [0.5, 200])
def test_truncated_exr(capsys, study, keep):
    data = (study / "render.exr").read_bytes()
    (study / "render.exr").write_bytes(data[:int(len(data) * keep) if keep < 1 else keep])
    assert_bad_input(run(capsys, "verify", study), "render.exr")


def test_non_image_render(capsys, study):
    (study / "render.exr").write_text("not an image")
    assert_bad_input(run(capsys, "compare", study / "render.exr", study / "scene.json"),
                     "render.exr", "cannot read as an image")


def test_size_mismatch(capsys, study, tmp_path):
    imageio.write_exr(tmp_path / "small.exr", np.zeros((12, 16, 3)))
    assert_bad_input(run(capsys, "compare", tmp_path / "small.exr", study / "scene.json"),
                     "16x12", "160x120", "do not belong together")


def test_unwritable_output_folder(capsys, study, tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    assert_bad_input(run(capsys, "evaluate", study / "scene.json", "-o", blocker / "ref.exr"),
                     "a_file")
    assert_bad_input(run(capsys, "compare", study / "render.exr", study / "scene.json",
                         "--report", blocker / "rep"), "a_file")
    assert_bad_input(run(capsys, "verify", study, "--report", blocker), "a_file",
                     "is a file, not a folder")
    assert_bad_input(run(capsys, "render", "--demo", "sphere", "-o", blocker / "out"), "a_file")
    assert blocker.read_text() == "x"


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into any folder")
def test_read_only_output_folder(capsys, study, tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        assert_bad_input(run(capsys, "evaluate", study / "scene.json", "-o", ro / "r.exr"),
                         "not writable")
    finally:
        ro.chmod(0o700)


def test_memory_refusal(capsys, tmp_path):
    # Blender's largest render (65536² = 4.3 Gpixel) anti-aliased holds whole sample passes:
    # about 2.3 TB, far past the fixed cap (limits.MEMORY_CAP), whatever the machine has free
    scene = study_scene(width=65536, height=65536)
    scene.render.aa_samples = 4
    scene.save(tmp_path / "scene.json")
    assert_bad_input(run(capsys, "evaluate", tmp_path / "scene.json", "-o",
                         tmp_path / "r.exr"), "65536x65536", "4 samples", "GiB",
                     "more than the 4 GiB", "MEMORY_CAP")
    assert not (tmp_path / "r.exr").exists()


def test_verify_missing_folder_and_files(capsys, tmp_path):
    assert_bad_input(run(capsys, "verify", tmp_path / "nowhere"), "no such study folder")
    assert_bad_input(run(capsys, "verify", tmp_path), "scene.json")


@pytest.mark.parametrize("argv, fragment", [
    ([], "choose a command"),
    (["paint"], "invalid choice"),
    (["evaluate", "scene.json"], "-o/--output"),
    (["compare", "r.exr"], "required"),
    (["compare", "r.exr", "s.json", "--tol", "abc"], "expected a number"),
    (["compare", "r.exr", "s.json", "--tol", "-1"], "> 0"),
    # 0 judges float renders bit for bit (and has no log scale for the heat-map)
    (["compare", "r.exr", "s.json", "--tol", "0"], "expected a finite number > 0, got 0"),
    # larger than any float32 difference (the property tests found 1e308 overflowing the
    # heat-map's scale)
    (["compare", "r.exr", "s.json", "--tol", "1e308"], "expected at most 3.4e+38"),
    (["render", "--demo", "x", "-o", "o", "--mode", "wire"], "invalid choice"),
    (["render", "--demo", "x", "-o", "o", "--resolution", "0", "10"], ">= 1"),
])
def test_bad_arguments(capsys, argv, fragment):
    assert_bad_input(run(capsys, *argv), fragment)


def test_help_exits_0(capsys):
    code, out, _ = run(capsys, "--help")
    assert code == 0 and "evaluate" in out and "verify" in out


def test_render_without_scene_or_demo(capsys, tmp_path):
    assert_bad_input(run(capsys, "render", "-o", tmp_path / "o"), "SCENE.blend", "--demo")


def test_render_missing_blend(capsys, tmp_path):
    assert_bad_input(run(capsys, "render", tmp_path / "x.blend", "-o", tmp_path / "o"),
                     "x.blend", "no such .blend file")


def test_render_osl_with_eevee(capsys, tmp_path):
    assert_bad_input(run(capsys, "render", "--demo", "sphere", "--backend", "osl", "--engine",
                         "eevee", "-o", tmp_path / "o"), "Cycles only")


def test_render_without_bpy(capsys, tmp_path, monkeypatch):
    # No Blender in this Python: find_spec("bpy") is None when sys.modules holds None for it.
    monkeypatch.delenv("PHONG_STUDY_BPY_PYTHON", raising=False)
    monkeypatch.setitem(sys.modules, "bpy", None)
    assert_bad_input(run(capsys, "render", "--demo", "sphere", "-o", tmp_path / "o"),
                     "no Blender (bpy)")


def test_render_with_a_missing_bpy_interpreter(capsys, tmp_path, monkeypatch):
    monkeypatch.setenv("PHONG_STUDY_BPY_PYTHON", str(tmp_path / "no-python"))
    assert_bad_input(run(capsys, "render", "--demo", "sphere", "-o", tmp_path / "o"),
                     "no-python")


def test_demo_unknown_name(capsys, tmp_path):
    pytest.importorskip("blender_phong.demo")
    # The message lists both kinds of demo: the classroom scripts and the evaluator scenes.
    assert_bad_input(run(capsys, "demo", "no-such-demo", "-o", tmp_path), "no-such-demo",
                     "triptych", "ellipsoid")


def test_demo_scripts_are_the_checkout_files(monkeypatch, tmp_path):
    from phong_cli.demos import demo_scripts

    repo = Path(__file__).resolve().parent.parent
    found = demo_scripts()
    assert found["triptych"] == repo / "demo_scenes" / "triptych.py"
    assert "_common" not in found  # helpers are not demos
    (tmp_path / "mine.py").write_text("")
    (tmp_path / "_helper.py").write_text("")
    monkeypatch.setenv("PHONG_STUDY_DEMOS", str(tmp_path))
    assert list(demo_scripts()) == ["mine"]


def test_demo_writes_its_image(capsys, tmp_path):
    demo = pytest.importorskip("blender_phong.demo")
    name = demo.NAMES[0]
    code, out, err = run(capsys, "demo", name, "-o", tmp_path, "--resolution", "40", "30")
    assert code == 0, err
    img = imageio.read_render(tmp_path / f"{name}.exr")
    assert img.size == (40, 30)
    assert img.rgb.max() > 0  # something is lit
    assert (tmp_path / f"{name}.png").is_file()


def test_programming_errors_keep_their_traceback(capsys, monkeypatch, tmp_path):
    # A bug is not disguised as bad input, nor given FAIL's exit 1: one line saying it is a
    # bug, exit 2, and its traceback kept in a file (tests/test_process_cases.py: the same
    # through the console script).
    import tempfile

    def broken(args):
        raise KeyError("bug")

    monkeypatch.setattr(command, "cmd_bench", broken)
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    code, _out, err = run(capsys, "bench")
    assert code == 2 and "internal error" in err and len(err.splitlines()) == 1, err
    (saved,) = tmp_path.glob("blender-phong-bug-*.txt")
    assert "KeyError: 'bug'" in saved.read_text()


# ---------------------------------------------------------------------------------------------
# the installed console script, in a subprocess


def test_console_script_good_and_bad(study):
    proc = subprocess.run([console_script(), "verify", str(study)], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("PASS") and proc.stderr == ""
    # A truncated EXR: one line on stderr at the file-descriptor level too (OpenEXR's C++
    # reader would print its own message there).
    data = (study / "render.exr").read_bytes()
    (study / "render.exr").write_bytes(data[:len(data) // 2])
    proc = subprocess.run([console_script(), "verify", str(study)], capture_output=True,
                          text=True, timeout=120)
    assert_bad_input((proc.returncode, proc.stdout, proc.stderr), "render.exr", "truncated")


def test_python_m_entry_point(study):
    # addon/verify.py runs `python -m blender_phong.cli verify OUT_DIR --json --tol T`.
    proc = subprocess.run([sys.executable, "-m", "blender_phong.cli", "verify", str(study),
                           "--json", "--tol", "0.0001"], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout.strip().splitlines()[-1])["passed"] is True


@pytest.mark.slow
@pytest.mark.blender
def test_render_then_verify_with_real_blender(capsys, tmp_path):
    import importlib.util

    if importlib.util.find_spec("phong_study.headless") is None:
        pytest.skip("phong_study.headless (the add-on's headless entry) is not there yet")
    out = tmp_path / "out"
    # --demo sphere is the headless entry's Blender scene (not an evaluator scene of demo.py)
    proc = subprocess.run([console_script(), "render", "--demo", "sphere", "--mode",
                           "phong", "--backend", "nodes", "--engine", "cycles", "-o", str(out),
                           "--resolution", "48", "36"], capture_output=True, text=True,
                          timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert (out / "render.exr").is_file() and (out / "scene.json").is_file()
    code, stdout, err = run(capsys, "verify", out)
    assert code == 0, stdout + err


def test_render_without_the_headless_entry(capsys, tmp_path, monkeypatch):
    # blender_phong installed on its own (as the extension's wheel is): no add-on package
    import importlib.util

    from phong_cli import blender_runner

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "phong_study" else real(name, *a))
    monkeypatch.setattr(blender_runner, "CHECKOUT_ADDON", tmp_path / "no-addon" / "__init__.py")
    assert_bad_input(run(capsys, "render", "--demo", "sphere", "-o", tmp_path / "o"),
                     "phong_study.headless")


def test_progress_bar_is_quiet_off_a_terminal_and_draws_when_forced():
    import io

    from blender_phong.progress import Progress

    quiet = io.StringIO()  # not a TTY
    with Progress("work", stream=quiet) as bar:
        bar(5, 10)
    assert quiet.getvalue() == ""

    forced = io.StringIO()
    with Progress("work", stream=forced, enabled=True, width=10, min_interval=0) as bar:
        bar(5, 10)
        assert bar.fraction == 0.5
        bar(0.25)  # a bare fraction
        assert bar.fraction == 0.25
        bar("shading", 0.75)  # a stage name and a fraction
    text = forced.getvalue()
    assert "work [#####.....]  50%" in text
    assert "work shading [########..]  75%" in text
    assert re.search(r"\[##########\] 100%  \d+\.\d s\x1b\[K\n$", text)


# ---------------------------------------------------------------------------------------------
# bad input, round two (docs/bad-input.md, "Round two"): refused up front, bounded, nothing
# overwritten, no stray files


@pytest.mark.parametrize("extra, fragments", [
    (["--samples", "2"], ("--samples", "square number", "got 2")),
    (["--samples", "1000000"], ("--samples: 1000000 samples is more than the 4096",)),
    (["--resolution", "70000", "10"], ("--resolution W: 70000 pixels is more than Blender "
                                       "renders (65536 a side)",)),
    (["--resolution", "2", "2"], ("--resolution W: expected at least 4 pixels",)),
    (["--demo", "ellipsoid"], ("--demo 'ellipsoid'", "built-in Blender scenes are sphere")),
])
def test_render_request_is_refused_before_blender_starts(capsys, tmp_path, monkeypatch, extra,
                                                         fragments):
    # A missing Blender interpreter would be the error if the request got that far.
    monkeypatch.setenv("PHONG_STUDY_BPY_PYTHON", str(tmp_path / "no-python"))
    out = tmp_path / "o"
    args = extra if "--demo" in extra else ["--demo", "sphere", *extra]
    assert_bad_input(run(capsys, "render", *args, "-o", out), *fragments)
    assert not out.exists()


def test_a_render_too_large_to_verify_is_refused_before_blender_starts(capsys, tmp_path,
                                                                        monkeypatch):
    monkeypatch.setenv("PHONG_STUDY_BPY_PYTHON", str(tmp_path / "no-python"))
    # 50000² = 2.5 Gpixel anti-aliased: about 1.3 TB to verify at 540 B a pixel
    assert_bad_input(run(capsys, "render", "--demo", "sphere", "--resolution", "50000", "50000",
                         "--samples", "4", "-o", tmp_path / "o"), "--resolution 50000 50000",
                     "GiB", "MEMORY_CAP", "could not be verified")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("output, fragment", [
    ("", "-o: expected an image file name ending in .exr or .png"),
    (".", "-o: expected an image file name"),
    ("{tmp}", "is a folder, expected an image file name"),
    ("{tmp}/ref.jpg", "expected a name ending in .exr"),
    ("{tmp}/scene.json", "expected a name ending in .exr"),
    # the scene's arrays file, were it named like an image
    ("{study}/arrays.exr", "would write arrays.exr over the input"),
])
def test_evaluate_output_must_be_a_new_image_file(capsys, study, tmp_path, output, fragment):
    doc = json.loads((study / "scene.json").read_text())
    doc["arrays"] = "arrays.exr"
    (study / "scene.npz").rename(study / "arrays.exr")
    (study / "scene.json").write_text(json.dumps(doc))
    before = {p.name: p.read_bytes() for p in study.iterdir()}
    target = output.format(tmp=tmp_path, study=study)
    assert_bad_input(run(capsys, "evaluate", study / "scene.json", "-o", target), fragment)
    assert {p.name: p.read_bytes() for p in study.iterdir()} == before


def test_compare_never_writes_its_report_over_the_render(capsys, study, tmp_path):
    # The example: `compare RENDER --report DIR` where DIR holds the render (a PNG
    # named like the report's own render.png).
    folder = tmp_path / "mine"
    folder.mkdir()
    ev_png = folder / "render.png"
    render = imageio.read_render(study / "render.exr")
    imageio.write_png(ev_png, render.rgb + 0.2)  # fails: the report would write its images
    before = ev_png.read_bytes()
    line = assert_bad_input(run(capsys, "compare", ev_png, study / "scene.json", "--report",
                                folder), "--report", "render.png", "over the input")
    assert str(ev_png) in line
    assert ev_png.read_bytes() == before
    assert sorted(p.name for p in folder.iterdir()) == ["render.png"]


def test_every_file_a_report_writes_is_guarded(capsys, study, tmp_path):
    # cli.REPORT_FILES is what the overwrite check knows compare.write_report writes: compare a
    # failing render with a report and see every name it wrote among them.
    render = imageio.read_render(study / "render.exr")
    imageio.write_exr(tmp_path / "worse.exr", render.rgb + 5e-4)
    code, _, _ = run(capsys, "compare", tmp_path / "worse.exr", study / "scene.json", "--report",
                     tmp_path / "r", "--reference-exr")
    assert code == 1
    written = {p.name for p in (tmp_path / "r").iterdir()}
    assert written == set(cli.REPORT_FILES)


def test_a_failed_command_leaves_no_folder_it_made(capsys, study, tmp_path, monkeypatch):
    from blender_phong import evaluate, raster

    bands = evaluate.bands
    monkeypatch.setattr(raster, "STRIP_PIXELS", 32 * 4)   # bands of 4 rows

    def failing_after_a_band(error):
        def fail(scene, progress=None, checked=False):
            stream = bands(scene, progress, checked)
            yield next(stream)                  # one band is written, then it fails
            raise error
        return fail

    monkeypatch.setattr(evaluate, "bands", failing_after_a_band(
        MemoryError("out of memory while shading")))
    target = tmp_path / "new" / "deeper" / "ref.exr"
    assert_bad_input(run(capsys, "evaluate", study / "scene.json", "-o", target),
                     "out of memory while shading")
    assert not (tmp_path / "new").exists()
    # an interrupted compare removes its new report folder (its half-written pictures in
    # it) the same way
    monkeypatch.setattr(evaluate, "bands", failing_after_a_band(KeyboardInterrupt()))
    code, _, err = run(capsys, "compare", study / "render.exr", study / "scene.json",
                       "--report", tmp_path / "rep" / "x")
    assert code == 2 and err.strip() == "blender-phong: error: stopped by SIGINT (Ctrl-C)"
    assert not (tmp_path / "rep").exists()


@pytest.mark.parametrize("channels, fragment", [
    (("A",), "holds only alpha (coverage) (channel A), not a colour render"),
    (("Z",), "holds only depth (channel Z), not a colour render"),
    (("R", "G"), "has channels R, G, expected R, G, B"),
])
def test_wrong_kind_of_image_is_bad_input(capsys, study, tmp_path, channels, fragment):
    import OpenImageIO as oiio

    path = tmp_path / "odd.exr"
    spec = oiio.ImageSpec(160, 120, len(channels), oiio.FLOAT)
    spec.channelnames = channels
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), spec)
    out.write_image(np.ones((120, 160, len(channels)), dtype=np.float32))
    out.close()
    assert_bad_input(run(capsys, "compare", path, study / "scene.json"), "odd.exr", fragment)


def test_an_exr_header_declaring_a_huge_image_is_refused_before_reading(capsys, study,
                                                                        tmp_path):
    import OpenImageIO as oiio

    path = tmp_path / "bomb.exr"
    spec = oiio.ImageSpec(4, 4, 3, oiio.FLOAT)
    spec.full_width = spec.full_height = 100_000   # the display window: 10 Gpixel
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), spec)
    out.write_image(np.ones((4, 4, 3), dtype=np.float32))
    out.close()
    assert path.stat().st_size < 2000
    assert_bad_input(run(capsys, "compare", path, study / "scene.json"), "bomb.exr",
                     "display window is 100000x100000 pixels", "65536")


def test_relative_outputs_land_in_the_current_folder(capsys, study, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, "evaluate", study / "scene.json", "-o", "ref.exr")
    assert code == 0, err
    assert (tmp_path / "ref.exr").is_file()
    code, _, err = run(capsys, "compare", study / "render.exr", study / "scene.json",
                       "--report", "rep")
    assert code == 0, err
    assert (tmp_path / "rep" / "report.json").is_file()
    assert_bad_input(run(capsys, "render", "--demo", "sphere", "-o", ""),
                     "the output folder is empty")


@pytest.mark.parametrize("text", ["[" * 100_000 + "]" * 100_000, '{"a": NaN}', "[1, 2]",
                                  '"just a string"'])
def test_a_broken_render_json_only_leaves_the_report_without_it(capsys, study, text):
    (study / "render.json").write_text(text)
    code, out, err = run(capsys, "verify", study, "--json")
    assert code == 0, err
    assert json.loads(out)["render_info"] is None


@pytest.mark.parametrize("edit, fragments", [
    # the overflow examples: each would have given inf or NaN pixels with exit 0
    (lambda d: d["lights"][0].update(intensity=1.7e308), ("can reach", "more than float64")),
    (lambda d: d["lights"][0].update(color=[1e300, 1.0, 1.0]),
     ("can reach 1.35e+300", "more than an EXR image (float32) holds")),
    (lambda d: d["lights"][0].update(attenuation=[1e-320, 0.0, 0.0]),
     ("can reach inf", "raise the attenuation's k_c")),
    (lambda d: d["objects"][0].update(matrix_world=[[1e200, 0, 0, 0], [0, 1e200, 0, 0],
                                                    [0, 0, 1e200, 0], [0, 0, 0, 1]]),
     ("objects['Sphere'].positions (after matrix_world): a coordinate reaches 1e+200",
      "scale the scene down")),
])
def test_overflowing_values_are_refused_not_rendered_as_inf(capsys, study, tmp_path, edit,
                                                             fragments):
    doc = json.loads((study / "scene.json").read_text())
    edit(doc)
    (study / "scene.json").write_text(json.dumps(doc))
    assert_bad_input(run(capsys, "evaluate", study / "scene.json", "-o", tmp_path / "r.exr"),
                     *fragments)
    assert not (tmp_path / "r.exr").exists()


def test_the_cores_own_command_line_has_the_verbs_without_blender(tmp_path):
    # `python -m blender_phong.cli` is what Verify and Export Handout run inside Blender, where
    # the extension holds the core alone: the verbs that drive Blender are not there, and a
    # .blend handout is one line naming the command that does it.
    proc = subprocess.run([sys.executable, "-m", "blender_phong.cli"], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr == ("blender-phong: error: choose a command: evaluate, compare, verify, "
                           "demo, handout, grade or explain (see `blender-phong --help`)\n")
    blend = tmp_path / "scene.blend"
    blend.write_bytes(b"BLENDER")
    proc = subprocess.run([sys.executable, "-m", "blender_phong.cli", "handout", str(blend),
                           "-o", str(tmp_path / "h")], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert "a .blend needs Blender" in proc.stderr and "`blender-phong handout`" in proc.stderr
    assert not (tmp_path / "h").exists()
    # the console command is the whole command line, in the order of --help
    proc = subprocess.run([console_script()], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "evaluate, compare, render, verify, demo, bench, handout, grade or explain" \
        in proc.stderr
