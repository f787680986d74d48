"""Every render setting has a decision (docs/scenes.md#render-settings): the RNA properties of
every owner in ``render_decisions.OWNERS`` are enumerated from the running Blender (both wheels),
so a setting a new Blender adds fails this test until it is decided; and every setting decided
``NEUTRALISE`` that this Blender has is set by a study render (its label is in the report that
render.json records).
"""

from __future__ import annotations

import json
import re

import pytest

from phong_cli import blender_runner

pytestmark = [pytest.mark.blender]

SCRIPT = r'''
import json
import bpy
import phong_study
from phong_study import render_decisions as rd, render_settings

phong_study.register()
scene = bpy.context.scene
layer = scene.view_layers[0]
owners = {"render": scene.render, "cycles": scene.cycles, "eevee": scene.eevee,
          "view_layer": layer, "view_layer.cycles": layer.cycles,
          "view_settings": scene.view_settings, "display_settings": scene.display_settings,
          "image_settings": scene.render.image_settings, "scene": scene}
assert set(owners) == set(rd.OWNERS)
missing, kinds, present = [], {}, set()
for owner, data in owners.items():
    for prop in data.bl_rna.properties:
        if prop.identifier == "rna_type":
            continue
        key = f"{owner}.{prop.identifier}"
        present.add(key)
        got = rd.decision(owner, prop.identifier)
        if got is None:
            missing.append(key)
        else:
            kinds[key] = got[0]
# a scene with what the study must undo: two view layers, an override, a camera with DOF
scene.view_layers.new("Second")
layer.material_override = bpy.data.materials.new("Override")
if hasattr(layer, "world_override"):
    layer.world_override = bpy.data.worlds.new("Override")
cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
scene.collection.objects.link(cam)
scene.camera = cam
labels = set()
for engine in ("CYCLES", "EEVEE"):
    undo = []
    labels |= {name for name, _, _ in render_settings.configure_study_render(scene, engine,
                                                                           undo=undo)}
    render_settings.restore_settings(undo)
print("RESULT", json.dumps({"missing": missing, "kinds": kinds, "labels": sorted(labels),
                            "present": sorted(present)}), flush=True)
from phong_study import headless
headless.finish(0)
'''


@pytest.fixture(scope="module")
def found(tmp_path_factory):
    script = tmp_path_factory.mktemp("decisions") / "decisions.py"
    script.write_text(SCRIPT)
    proc = blender_runner.run_script(script, [], capture=True, timeout=600)
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")]
    assert lines, proc.stdout[-2000:] + proc.stderr[-3000:]
    return json.loads(lines[0][len("RESULT "):])


def test_every_render_setting_blender_exposes_has_a_decision(found):
    assert found["missing"] == [], "undecided render settings: " + ", ".join(found["missing"])
    assert len(found["kinds"]) > 400  # the owners' properties were really enumerated


def _owner_key(label):
    """A report label as a decision key: view_layers['X'].use -> view_layer.use."""
    return re.sub(r"^view_layers\['[^']*'\]", "view_layer", label)


def test_every_neutralised_setting_is_set_by_a_study_render(found):
    set_keys = {_owner_key(label) for label in found["labels"]}
    neutralised = {k for k, kind in found["kinds"].items() if kind == "neutralise"}
    # aovs are added (a note), world is the scene's pointer: both in the report under their
    # own labels
    unset = sorted(k for k in neutralised if k not in set_keys
                   and not any(label.startswith(k + "[") for label in set_keys))
    assert unset == [], "decided 'neutralise' but not set: " + ", ".join(unset)
