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


OPERATORS = r"""
import json, os, sys
import bpy
out, names = sys.argv[sys.argv.index("--") + 1:][:2]
bpy.ops.object.select_all(action="DESELECT")
for name in names.split(","):
    bpy.data.objects[name].select_set(True)
bpy.context.view_layer.objects.active = bpy.data.objects[names.split(",")[0]]
got = {"apply": sorted(bpy.ops.phong.apply_study())}
bpy.context.scene.phong_study.output_dir = out
got["render"] = sorted(bpy.ops.phong.render_study())
print("PHONG_RESULT " + json.dumps(got), flush=True)
"""

#: scene → what a user selects before Apply Study: on the excluded-collection scene the GUI used
#: to refuse the excluded mesh ("shows no Phong Study material"), on the collection-instance
#: scene it refused the instances; the instancer stands for what it instances.
OPERATOR_SCENES = {"excluded_collection": "Sphere", "collection_instance": "Sphere,Grove0"}


def _objects(real, folder):
    with open(folder / "scene.json", encoding="utf-8") as f:
        return sorted(len(ob.get("triangles", [])) if isinstance(ob, dict) else 0
                      for ob in json.load(f)["objects"])


@pytest.mark.parametrize("name", sorted(OPERATOR_SCENES))
def test_the_operators_render_the_scene_as_the_cli_does(real, blends, name):
    """The GUI's buttons in the real Blender (Apply Study, Render Study, run headless with the
    installed extension): Render Study finishes, the render verifies PASS, and it describes as
    many objects as ``blender-phong render`` of the same file, which also PASSes."""
    script = blends / "operators.py"
    script.write_text(OPERATORS)
    out = blends / f"operators-{name}"
    proc = real.blender(["--background", real.path(blends / f"{name}.blend"),
                         "--python", real.path(script), "--", real.path(out),
                         OPERATOR_SCENES[name]])
    got = emitted(proc.stdout)
    assert got == {"apply": ["FINISHED"], "render": ["FINISHED"]}, \
        proc.stdout[-3000:] + proc.stderr[-3000:]
    verdict = cli(real, "verify", real.path(out / "render"))
    assert verdict.returncode == 0 and verdict.stdout.startswith("PASS"), \
        verdict.stdout + json.dumps(got)
    by_cli = blends / f"cli-{name}"
    proc = cli(real, "render", "--blender", real.rb.blender, real.path(blends / f"{name}.blend"),
               "-o", real.path(by_cli))
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    cli_verdict = cli(real, "verify", real.path(by_cli))
    assert cli_verdict.returncode == 0 and cli_verdict.stdout.startswith("PASS")
    with open(out / "render" / "scene.json", encoding="utf-8") as f:
        ours = len(json.load(f)["objects"])
    with open(by_cli / "scene.json", encoding="utf-8") as f:
        theirs = len(json.load(f)["objects"])
    assert ours == theirs, (ours, theirs)
