"""The headless CLI pointed at the real Blender: ``blender-phong render --blender PATH`` and
``blender-phong demo NAME --blender PATH``, run the way a Linux user with a distribution's
Blender would: inside that system (its python3, numpy and OpenImageIO), from the checkout. The
same CLI with the bpy wheel is tests/blender/test_variants.py and tests/blender/test_demos.py.

What a person reads in the terminal is checked too: a few lines saying what is rendered, where
it went and the verdict; Blender's own log (its "Saved: ..." lines here, Cycles' ``Fra:1
Mem:...`` lines with the bpy wheel) goes to blender.log unless --verbose."""

import json

import pytest

pytestmark = [pytest.mark.real_blender, pytest.mark.slow]


def cli(real, *args, timeout=900):
    project = real.path(real.project)
    return real.rb.run(["python3", "-m", "phong_cli", *args],
                       env={"PYTHONPATH": project, "PYTHONNOUSERSITE": "1"}, cwd=project,
                       timeout=timeout)


@pytest.fixture(scope="module")
def rendered(real):
    out = real.folder("cli-render")
    proc = cli(real, "render", "--blender", real.rb.blender, "--demo", "sphere", "--mode",
               "gouraud", "-o", real.path(out), "--resolution", "160", "120")
    return out, proc


def test_render_with_the_real_blender_prints_a_few_readable_lines(rendered, real):
    out, proc = rendered
    assert proc.returncode == 0, (proc.stdout[-3000:], proc.stderr[-3000:])
    lines = [s for s in proc.stdout.splitlines() if s.strip()]
    assert len(lines) <= 5, proc.stdout
    assert f"in Blender {real.version}" in lines[0] and "gouraud" in lines[0], lines
    assert any(line.startswith("render: ") and "render.exr" in line for line in lines), lines
    assert "Fra:" not in proc.stdout + proc.stderr and proc.stderr.strip() == "", proc.stderr
    assert "Saved: '" not in proc.stdout
    log = (out / "blender.log").read_text()
    assert "Saved: '" in log, log[-2000:]  # Blender's own log is kept, out of the way
    info = json.loads((out / "render.json").read_text())
    assert info["blender"].startswith(real.version) and info["resolution"] == [160, 120]


def test_verify_of_that_render_passes(rendered, real):
    out, _ = rendered
    proc = cli(real, "verify", real.path(out))
    assert proc.returncode == 0 and proc.stdout.startswith("PASS"), proc.stdout + proc.stderr


def test_render_verbose_shows_blenders_log_and_every_setting(real):
    out = real.folder("cli-verbose")
    proc = cli(real, "render", "--blender", real.rb.blender, "--demo", "sphere", "-o",
               real.path(out), "--resolution", "64", "48", "--verbose")
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "Saved: '" in proc.stdout and "cycles.use_denoising = False" in proc.stdout
    assert not (out / "blender.log").exists()


def test_demo_with_the_real_blender(real):
    out = real.folder("cli-demo")
    proc = cli(real, "demo", "terms", "--blender", real.rb.blender, "-o", real.path(out),
               "--resolution", "160", "120")
    assert proc.returncode == 0, (proc.stdout[-3000:], proc.stderr[-3000:])
    assert "demo terms: 2/2 checks passed" in proc.stdout
    assert "Fra:" not in proc.stdout and len(proc.stdout.splitlines()) <= 8, proc.stdout


def test_a_missing_blender_program_is_one_line_and_exit_2(real):
    proc = cli(real, "render", "--blender", "/nowhere/blender", "--demo", "sphere", "-o",
               real.path(real.folder("cli-missing")))
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "/nowhere/blender" in proc.stderr
