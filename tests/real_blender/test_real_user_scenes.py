"""Users' own scenes (docs/scenes.md) in the real Blender: a few scenes of the catalogue
(tests/user_scenes.py) built by the real Blender, rendered with ``blender-phong render
--blender`` and verified; and the same scene through the add-on's operators in that Blender (the
GUI's Apply Study and Render Study, run headless with the installed extension): the same
answers as the CLI. The wheel runs the whole catalogue (tests/blender/test_user_scenes.py)."""

import json
import sys
from pathlib import Path

import pytest
from conftest import emitted

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import user_scenes  # noqa: E402  -- tests/user_scenes.py, without bpy here

pytestmark = [pytest.mark.real_blender, pytest.mark.slow]

SCENES = ("excluded_collection", "holdout_object", "border_crop", "collection_instance",
          "freestyle", "gn_is_viewport", "shadow_catcher")


def cli(real, *args, timeout=900):
    project = real.path(real.project)
    return real.rb.run(["python3", "-m", "phong_cli", *args],
                       env={"PYTHONPATH": project, "PYTHONNOUSERSITE": "1"}, cwd=project,
                       timeout=timeout)


@pytest.fixture(scope="module")
def blends(real):
    folder = real.folder("user-scenes")
    script = real.path(real.project / "tests" / "user_scenes.py")
    proc = real.blender(["--background", "--factory-startup", "--python", script, "--",
                         real.path(folder), *SCENES])
    assert proc.returncode == 0 and "BUILT" in proc.stdout, proc.stdout[-2000:] + \
        proc.stderr[-2000:]
    return folder


@pytest.mark.parametrize("name", SCENES)
def test_the_real_blender_renders_each_scene_that_passes_or_refuses_it(real, blends, name):
    expected = user_scenes.EXPECTED[name]
    out = blends / f"{name}-out"
    proc = cli(real, "render", "--blender", real.rb.blender, real.path(blends / f"{name}.blend"),
               "-o", real.path(out))
    if expected is not None:
        assert proc.returncode == 2, proc.stdout[-2000:] + proc.stderr[-2000:]
        line = proc.stderr.strip().splitlines()[-1]
        assert all(f in line for f in expected), line
        return
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    verdict = cli(real, "verify", real.path(out))
    assert verdict.returncode == 0 and verdict.stdout.startswith("PASS"), verdict.stdout


OPERATORS = r'''
import json, os, sys
import bpy
out = sys.argv[sys.argv.index("--") + 1]
sphere = bpy.data.objects["Sphere"]
bpy.ops.object.select_all(action="DESELECT")
sphere.select_set(True)
bpy.context.view_layer.objects.active = sphere
got = {"apply": sorted(bpy.ops.phong.apply_study())}
bpy.context.scene.phong_study.output_dir = out
got["render"] = sorted(bpy.ops.phong.render_study())
print("PHONG_RESULT " + json.dumps(got), flush=True)
'''


def test_the_operators_render_the_excluded_collection_scene_as_the_cli_does(real, blends):
    """The GUI's buttons in the real Blender, on the scene whose excluded mesh the GUI used to
    refuse ("shows no Phong Study material"): Render Study finishes and the render verifies."""
    script = blends / "operators.py"
    script.write_text(OPERATORS)
    out = blends / "operators-out"
    proc = real.blender(["--background", real.path(blends / "excluded_collection.blend"),
                         "--python", real.path(script), "--", real.path(out)])
    got = emitted(proc.stdout)
    assert got == {"apply": ["FINISHED"], "render": ["FINISHED"]}, \
        proc.stdout[-3000:] + proc.stderr[-3000:]
    verdict = cli(real, "verify", real.path(out / "render"))
    assert verdict.returncode == 0 and verdict.stdout.startswith("PASS"), \
        verdict.stdout + json.dumps(got)
