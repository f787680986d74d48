"""Nothing of the user's is lost through the operators: Undo after Apply, Apply twice, Restore
after the study material itself was edited or deleted, the user's render settings after a study
render, and the render-side bad inputs test_addon_bad_input.py does not reach (negative and NaN
values set from Python, a text object that renders, no lights, a GPU device with OSL).

Interactive undo (Ctrl+Z in a window) cannot run headless; what runs here is Blender's own undo
stack: the operator called with ``undo=True`` (as the UI calls it, which pushes a step because
``bl_options`` has 'UNDO'), then ``bpy.ops.ed.undo()`` with the wheel's one window in a context
override. docs/bad-input.md lists what each test covers.
"""

import textwrap

import addon_harness
import pytest

pytestmark = [pytest.mark.blender]

#: Ends every script: bpy 4.5 can hang in its exit handlers after a render or with classes
#: registered, so unregister and leave without them once the result is out.
EXIT = r'''
phong_study.unregister()
from phong_study import headless
headless.finish(0)
'''


def run(body, tmp_path, args=None):
    """addon_harness.run with EXIT appended to the (dedented) body."""
    return addon_harness.run(textwrap.dedent(body) + EXIT, tmp_path, args=args)


def test_every_operator_that_changes_data_is_on_the_undo_stack(tmp_path):
    result, _ = run(r'''
        from phong_study import operators
        emit({cls.bl_idname: sorted(cls.bl_options) for cls in operators.classes})
    ''', tmp_path)
    # apply/restore/set_mode edit materials and slots; the render operators may add AOVs and
    # write the verify result into the scene: all of them must be undoable.
    # Study View sets the scene's view settings. Open Folder and Copy Path change no data.
    read_only = {"phong.open_folder", "phong.copy_path"}
    assert set(result) - read_only == {"phong.apply_study", "phong.restore", "phong.set_mode",
                                       "phong.render_study", "phong.render_comparison",
                                       "phong.verify", "phong.study_view",
                                       "phong.export_handout"}
    for idname, options in result.items():
        if idname in read_only:
            assert "UNDO" not in options, (idname, options)
        else:
            assert "UNDO" in options and "REGISTER" in options, (idname, options)


def test_undo_after_apply_restores_the_previous_state(tmp_path):
    result, _ = run(r'''
        def undo_or_redo(op):
            # The wheel's context has no window; the window manager still has one.
            with bpy.context.temp_override(window=bpy.context.window_manager.windows[0]):
                return sorted(op())

        standard_scene()
        select("Sphere", "Box", "Bare", "Twin1")
        bpy.ops.ed.undo_push(message="scene built")
        before = fingerprint()
        applied_res = sorted(bpy.ops.phong.apply_study("EXEC_DEFAULT", True))
        applied = fingerprint()
        undo = undo_or_redo(bpy.ops.ed.undo)
        after_undo = fingerprint()
        redo = undo_or_redo(bpy.ops.ed.redo)
        after_redo = fingerprint()
        # And Restore is undoable too: undo it and the study is back.
        select("Sphere", "Box", "Bare", "Twin1")
        restored_res = sorted(bpy.ops.phong.restore("EXEC_DEFAULT", True))
        restored = fingerprint()
        undo_restore = undo_or_redo(bpy.ops.ed.undo)
        after_undo_restore = fingerprint()
        emit({"applied_res": applied_res, "undo": undo, "redo": redo,
              "restored_res": restored_res, "undo_restore": undo_restore,
              "apply_changed": len(diff(before, applied)),
              "undo_diff": diff(before, after_undo),
              "redo_diff": diff(applied, after_redo),
              "restore_diff": diff(before, restored),
              "undo_restore_diff": diff(applied, after_undo_restore)})
    ''', tmp_path)
    assert result["applied_res"] == ["FINISHED"]
    assert result["apply_changed"] > 0  # Apply did change the file
    assert result["undo"] == ["FINISHED"] and result["redo"] == ["FINISHED"]
    assert result["undo_diff"] == []
    assert result["redo_diff"] == []
    assert result["restored_res"] == ["FINISHED"] and result["restore_diff"] == []
    assert result["undo_restore"] == ["FINISHED"]
    assert result["undo_restore_diff"] == []


def test_apply_twice_and_with_a_growing_selection_is_idempotent(tmp_path):
    result, stdout = run(r'''
        standard_scene()
        original = fingerprint()
        select("Sphere")
        first = call(bpy.ops.phong.apply_study)
        once = fingerprint()
        again = call(bpy.ops.phong.apply_study)
        twice = fingerprint()
        # A second Apply over a larger selection: Sphere must keep remembering Red, not its
        # own study material.
        select("Sphere", "Box")
        grown = call(bpy.ops.phong.apply_study)
        sphere = bpy.data.objects["Sphere"]
        remembered = [r.data_material_name for r in sphere.phong_study.originals]
        restored = call(bpy.ops.phong.restore)
        emit({"first": first, "again": again, "grown": grown, "restored": restored,
              "twice": diff(once, twice), "remembered": remembered,
              "after": [d for d in diff(original, fingerprint()) if "/selected" not in d]})
    ''', tmp_path)
    assert result["first"] == result["again"] == result["grown"] == [["FINISHED"], None]
    assert result["twice"] == []
    assert result["remembered"] == ["Red"]
    assert result["restored"] == [["FINISHED"], None]
    assert result["after"] == []
    assert "1 already had it and were rebuilt" in stdout


def test_restore_after_the_user_edited_or_deleted_the_study_material(tmp_path):
    result, stdout = run(r'''
        standard_scene()
        original = fingerprint()
        select("Sphere", "Box")
        call(bpy.ops.phong.apply_study)
        # Edited: the study material's own values (that is what the study is for).
        bpy.data.materials["Red · Phong Study"].phong_study.diffuse = (0.1, 0.9, 0.1)
        # Deleted: the user removes a study material outright; Box's first slot is left empty.
        bpy.data.materials.remove(bpy.data.materials["Blue · Phong Study"])
        res = call(bpy.ops.phong.restore)
        slots = {n: [[s.link, s.material.name if s.material else None]
                     for s in bpy.data.objects[n].material_slots] for n in ("Sphere", "Box")}
        emit({"res": res, "slots": slots,
              "after": [d for d in diff(original, fingerprint()) if "/selected" not in d],
              "study_left": sorted(m.name for m in bpy.data.materials
                                   if m.phong_study.is_study)})
    ''', tmp_path)
    assert result["res"] == [["FINISHED"], None]
    # Both originals come back exactly; the study materials are gone.
    assert result["slots"]["Sphere"] == [["DATA", "Red"]]
    assert result["slots"]["Box"] == [["DATA", "Blue"], ["OBJECT", "Gold"]]
    assert result["study_left"] == []
    assert result["after"] == []
    assert "Restored the original materials of 2 object(s)" in stdout


RENDER_SIDE = r'''
tmp = sys.argv[1]
scene = standard_scene()
study_sphere()
scene.phong_study.output_dir = os.path.join(tmp, "out")
mat = bpy.data.materials["Red · Phong Study"]
s = mat.phong_study
results = {}


def case(name, op, setup, undo):
    setup()
    before = fingerprint()
    res, err = call(op)
    results[name] = {"res": res, "err": err, "diff": diff(before, fingerprint())}
    undo()


R, V = bpy.ops.phong.render_study, bpy.ops.phong.verify


def put(key, value):
    """Set the ID property behind a study value, as a script can, bypassing min=0."""
    return lambda: s.__setitem__(key, value)


RED, GREY = (0.8, 0.1, 0.1), (0.5, 0.5, 0.5)


# Values set from Python with float tuples bypass the properties' min=0 (ID properties).
case("negative_diffuse_render", R, put("diffuse", (-1.0, 0.0, 0.0)), put("diffuse", RED))
case("negative_diffuse_verify", V, put("diffuse", (-1.0, 0.0, 0.0)), put("diffuse", RED))
case("nan_specular_verify", V, put("specular", (0.5, float("nan"), 0.5)), put("specular", GREY))
case("inf_ambient_render", R, put("ambient", (0.0, float("inf"), 0.0)),
     put("ambient", (0.05, 0.05, 0.05)))
case("negative_exponent_verify", V, put("exponent", -2.0), put("exponent", 32.0))
# An int tuple, as a quick script would write it, is read as the same floats.
case("int_tuple_diffuse_render", R, put("diffuse", (-1, 0, 0)), put("diffuse", RED))
# A text object that renders (the default body "Text" has faces): refused at render time.
text = link(bpy.data.objects.new("Label", bpy.data.curves.new("LabelData", "FONT")))
def nothing(): pass
def hide_text(): text.hide_render = True
case("text_render", R, nothing, hide_text)
emit(results)
'''

RENDER_SIDE_EXPECT = {
    "negative_diffuse_render": "Material 'Red · Phong Study' has diffuse (-1, 0, 0): set each "
                               "channel to a finite value ≥ 0 in the Phong Study panel",
    "negative_diffuse_verify": "Material 'Red · Phong Study' has diffuse (-1, 0, 0)",
    "nan_specular_verify": "Material 'Red · Phong Study' has specular (0.5, nan, 0.5)",
    "int_tuple_diffuse_render": "Material 'Red · Phong Study' has diffuse (-1, 0, 0)",
    "inf_ambient_render": "Material 'Red · Phong Study' has ambient (0, inf, 0)",
    "negative_exponent_verify": "Material 'Red · Phong Study' has exponent -2",
    "text_render": "'Label' is a text object that renders, but the study shades meshes only: "
                   "convert it with Object › Convert › Mesh and apply the study, or disable "
                   "it in renders",
}


def test_render_side_bad_values_are_refused_and_change_nothing(tmp_path):
    result, _ = run(RENDER_SIDE, tmp_path, args=[str(tmp_path)])
    for name, expected in RENDER_SIDE_EXPECT.items():
        r = result[name]
        assert r["res"] is None, (name, r)
        assert r["err"].startswith("Error: ") and expected in r["err"], (name, r["err"])
        assert r["diff"] == [], (name, r["diff"])
    assert not (tmp_path / "out" / "render" / "render.exr").exists()


@pytest.mark.slow
def test_a_study_render_gives_back_the_users_render_settings(tmp_path):
    result, stdout = run(r'''
        import sys
        tmp = sys.argv[1]
        scene = standard_scene()
        # The user's own settings, far from the study's (set after the OSL switch below,
        # since building an OSL material sets cycles.device itself).
        scene.render.engine = "CYCLES"
        scene.cycles.samples = 77
        scene.cycles.use_denoising = True
        scene.render.film_transparent = True
        scene.render.filepath = "//my_renders/"
        scene.view_settings.view_transform = "Filmic" if bpy.app.version < (4, 0, 0) else "AgX"
        user_world = bpy.data.worlds.new("MyWorld")
        scene.world = user_world

        def settings():
            c, r = scene.cycles, scene.render
            return {"engine": r.engine, "device": c.device, "samples": c.samples,
                    "denoise": c.use_denoising, "transparent": r.film_transparent,
                    "filepath": r.filepath, "view": scene.view_settings.view_transform,
                    "world": scene.world.name, "format": r.image_settings.file_format,
                    "filter": c.filter_width, "bounces": c.max_bounces}

        study_sphere()
        bpy.data.materials["Red · Phong Study"].phong_study.backend = "OSL"
        scene.cycles.device = "GPU"
        scene.phong_study.output_dir = tmp
        before_settings, before = settings(), fingerprint()
        res = call(bpy.ops.phong.render_study)
        after = fingerprint()
        emit({"res": res, "before": before_settings, "after": settings(),
              "diff": [d for d in diff(before, after) if not d.startswith("/aovs")],
              "aovs_before": before["aovs"], "aovs_after": after["aovs"],
              "user_world_users": user_world.users})
    ''', tmp_path, args=[str(tmp_path)])
    assert result["res"] == [["FINISHED"], None], result
    assert (tmp_path / "render" / "render.exr").is_file()
    assert result["after"] == result["before"]
    assert result["before"]["device"] == "GPU"  # OSL ran: the study rendered on the CPU
    assert result["diff"] == []
    # The one lasting addition: the AOVs the study shaders write, registered on the view layer
    # (documented in render_settings.restore_settings; harmless to the user's own renders).
    assert [a for a in result["aovs_after"][0] if a not in result["aovs_before"][0]] in (
        [], ["ambient", "diffuse", "specular"])


@pytest.mark.slow
def test_no_lights_render_warns_and_is_black(tmp_path):
    import numpy as np

    from blender_phong import imageio

    result, stdout = run(r'''
        import sys
        scene = standard_scene()
        for name in ("Lamp", "Sun"):
            bpy.data.objects.remove(bpy.data.objects[name])
        study_sphere()
        scene.phong_study.output_dir = sys.argv[1]
        emit({"res": call(bpy.ops.phong.render_study)})
    ''', tmp_path, args=[str(tmp_path)])
    assert result["res"] == [["FINISHED"], None]
    assert ("Warning: Scene 'Scene' has no point or sun light: the render is black "
            "(the formula sums over lights, ambient included)") in stdout
    render = imageio.read_render(tmp_path / "render" / "render.exr")
    assert np.all(render.rgb == 0.0)
