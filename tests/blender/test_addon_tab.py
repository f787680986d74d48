"""The Phong tab as a Blender user expects it
(docs/gui.md#the-phong-tab-as-a-blender-user-expects-it), in real bpy: one engine (the tab's is
Blender's), '//' output paths as Blender's own, a Last Result that belongs to one run and says when
it is out of date, the viewport's colours checked against the study's, texts that fit."""

import os
import textwrap

import pytest
from addon_harness import run

pytestmark = [pytest.mark.blender]

#: Draws a panel into a recording layout: the labels it shows and the operators it offers.
RECORDER = r'''
from types import SimpleNamespace
from phong_study import ui


class Recorder:
    def __init__(self, log):
        self._log = log

    def _child(self, *args, **kw):
        return Recorder(self._log)

    row = column = box = split = _child

    def label(self, text="", **kw):
        self._log.append(("label", text))

    def operator(self, idname, text=None, **kw):
        self._log.append(("op", idname))
        return SimpleNamespace()

    def prop(self, data, path, **kw):
        self._log.append(("prop", path))

    def prop_enum(self, data, path, value, text=None, **kw):
        self._log.append(("enum", f"{path}={value}:{text}"))

    def progress(self, **kw):
        pass

    def separator(self, **kw):
        pass


def drawn(cls, ob=None, width=300):
    log = []
    ctx = SimpleNamespace(scene=bpy.context.scene, object=ob,
                          material=ob.active_material if ob is not None else None,
                          window_manager=bpy.context.window_manager,
                          region=SimpleNamespace(width=width), preferences=bpy.context.preferences)
    if hasattr(cls, "poll") and not cls.poll(ctx):
        return None
    cls.draw(SimpleNamespace(layout=Recorder(log)), ctx)
    return log


def labels(cls, ob=None, width=300):
    return [t for kind, t in drawn(cls, ob, width) or () if kind == "label"]
'''


def tab(body):
    """A test body after the recorder."""
    return RECORDER + textwrap.dedent(body)


def test_one_engine_the_tabs_is_blenders(tmp_path):
    result, _ = run(tab(r'''
        from blender_phong import tolerances
        scene = standard_scene()
        st = scene.phong_study
        seen = {}
        scene.render.engine = EEVEE  # Blender's default in 4.x and 5.x
        seen["blender_eevee"] = st.engine
        st.engine = "CYCLES"  # chosen in the Phong tab
        seen["tab_cycles"] = scene.render.engine
        st.engine = "EEVEE"
        seen["tab_eevee"] = scene.render.engine
        seen["eevee_tolerance"] = phong_study.properties.effective_tolerance(st)
        scene.render.engine = "CYCLES"  # chosen in Render Properties
        seen["blender_cycles"] = st.engine
        seen["cycles_tolerance"] = phong_study.properties.effective_tolerance(st)
        scene.render.engine = "BLENDER_WORKBENCH"  # not a study engine: the tab's last choice
        seen["workbench"] = st.engine
        seen["workbench_note"] = labels(ui.PHONG_PT_viewport_render)
        scene.render.engine = "CYCLES"
        seen["cycles_note"] = labels(ui.PHONG_PT_viewport_render)
        emit(seen)
    '''), tmp_path)
    assert result["blender_eevee"] == "EEVEE"
    assert result["tab_cycles"] == "CYCLES"
    assert result["tab_eevee"] in ("BLENDER_EEVEE", "BLENDER_EEVEE_NEXT")
    assert result["blender_cycles"] == "CYCLES"
    assert result["eevee_tolerance"] == 2e-3 and result["cycles_tolerance"] == 1e-4
    assert result["workbench"] == "EEVEE"  # the last one chosen in the tab
    note = " ".join(result["workbench_note"])
    assert "Workbench" in note and "study renders with EEVEE" in note, note
    # Where the study's picture is, said whatever the engine: F12 is Blender's own render.
    for key in ("workbench_note", "cycles_note"):
        text = " ".join(result[key])
        assert "F12" in text and "The study's picture: Render Study." in text, text
    assert "Workbench" not in " ".join(result["cycles_note"])


def test_the_variants_name_eevee_as_each_blender_does():
    from blender_phong import variants
    assert variants.blender_engine_id("eevee", (4, 5, 18)) == "BLENDER_EEVEE_NEXT"
    assert variants.blender_engine_id("EEVEE", (5, 0, 0)) == "BLENDER_EEVEE"
    assert variants.blender_engine_id("cycles", (4, 5, 0)) == "CYCLES"
    assert [variants.engine_of(e) for e in ("CYCLES", "BLENDER_EEVEE", "BLENDER_EEVEE_NEXT",
                                            "BLENDER_WORKBENCH")] == ["cycles", "eevee",
                                                                      "eevee", None]


def test_output_folder_takes_blenders_relative_paths(tmp_path):
    result, _ = run(tab(r'''
        import os, sys
        from phong_study import preflight
        scene = standard_scene()
        st = scene.phong_study
        prop = st.bl_rna.properties["output_dir"]
        seen = {"relative_ok": prop.is_path_supports_blend_relative, "default": st.output_dir}
        seen["unsaved_note"] = labels(ui.PHONG_PT_viewport_render)
        try:
            preflight.output_folder(scene)
        except preflight.StudyError as exc:
            seen["unsaved_refusal"] = str(exc)
        blend = os.path.join(sys.argv[1], "lesson", "study.blend")
        os.makedirs(os.path.dirname(blend))
        bpy.ops.wm.save_as_mainfile(filepath=blend)
        seen["saved_note"] = labels(ui.PHONG_PT_viewport_render)
        seen["resolved"] = preflight.output_folder(scene)
        emit(seen)
    '''), tmp_path, args=[str(tmp_path)])
    assert result["relative_ok"] is True and result["default"] == "//phong_study/"
    assert "save the file first" in " ".join(result["unsaved_note"])
    assert "not saved" in result["unsaved_refusal"]
    assert "save the file first" not in " ".join(result["saved_note"])
    assert result["resolved"] == str(tmp_path / "lesson" / "phong_study")


def test_the_panel_says_when_the_viewport_is_not_the_formula(tmp_path):
    result, _ = run(tab(r'''
        from phong_study import view_settings
        scene = standard_scene()
        scene.view_settings.view_transform = "AgX"
        seen = {}
        study_sphere()
        sphere = bpy.data.objects["Sphere"]
        seen["after_apply"] = view_settings.differences(scene)
        seen["quiet"] = labels(ui.PHONG_PT_viewport, sphere)
        vs = scene.view_settings
        vs.view_transform = "AgX"
        seen["agx"] = view_settings.differences(scene)
        seen["warning"] = labels(ui.PHONG_PT_viewport, sphere)
        seen["button"] = ("op", "phong.study_view") in drawn(ui.PHONG_PT_viewport, sphere)
        vs.view_transform = "Standard"
        vs.exposure, vs.gamma = 0.5, 1.2
        seen["exposure_gamma"] = view_settings.differences(scene)
        seen["click"] = call(bpy.ops.phong.study_view)
        seen["after_click"] = view_settings.differences(scene)
        call(bpy.ops.phong.restore)
        seen["after_restore"] = vs.view_transform  # the user's own, from before Apply
        emit(seen)
    '''), tmp_path)
    assert result["after_apply"] == []
    assert not any("not the formula" in t for t in result["quiet"])
    assert result["agx"] == ["view transform"]
    assert any("not the formula" in t for t in result["warning"]), result["warning"]
    assert any("view transform" in t for t in result["warning"])
    assert result["button"]
    assert result["exposure_gamma"] == ["exposure", "gamma"]
    assert result["click"] == [["FINISHED"], None]
    assert result["after_click"] == []
    assert result["after_restore"] == "AgX"


def test_the_hint_fits_the_case_and_texts_fit_the_width(tmp_path):
    result, _ = run(tab(r'''
        scene = standard_scene()
        seen = {}
        select()
        seen["nothing"] = labels(ui.PHONG_PT_viewport, None)
        select("Sphere")
        seen["mesh"] = labels(ui.PHONG_PT_viewport, bpy.data.objects["Sphere"])
        seen["lamp"] = labels(ui.PHONG_PT_viewport, bpy.data.objects["Lamp"])
        study_sphere()
        sphere = bpy.data.objects["Sphere"]
        seen["modes"] = [t for kind, t in drawn(ui.PHONG_PT_material, sphere)
                         if kind == "enum" and t.startswith("shading_mode")]
        path = "/root/a-rather-long-folder/phong_study/verify/report.json"
        width = lambda t: 6.5 * len(t)
        pieces = [p + "/" for p in path.split("/")[:-1] if p] + ["report.json"]
        seen["lines"] = ui._fit_lines(pieces, "", lambda t: width(t) <= 150)
        seen["joined"] = "/" + "".join(seen["lines"])
        seen["words"] = ui._fit_lines("The study's picture: Render Study.".split(),
                                      " ", lambda t: width(t) <= 100)
        emit(seen)
    '''), tmp_path)
    assert " ".join(result["nothing"]).startswith("Select a mesh")
    mesh = " ".join(result["mesh"])
    assert "Apply Study" in mesh and "'Sphere'" in mesh and "Select a mesh" not in mesh, mesh
    assert "not a mesh" in " ".join(result["lamp"])
    # The material tab's mode: three short buttons, not a cut-off "Gouraud · per ver...".
    assert result["modes"] == ["shading_mode=FLAT:Flat", "shading_mode=GOURAUD:Gouraud",
                               "shading_mode=PHONG:Phong"]
    assert result["joined"] == "/root/a-rather-long-folder/phong_study/verify/report.json"
    assert all(6.5 * len(line) <= 150 for line in result["lines"]), result["lines"]
    assert all(6.5 * len(line) <= 100 for line in result["words"]), result["words"]
    assert " ".join(result["words"]) == "The study's picture: Render Study."


@pytest.mark.slow
def test_last_result_belongs_to_one_run_and_says_when_it_is_out_of_date(tmp_path):
    """Verify, then Render Study: the verdict goes (the render's run is shown, with its mode,
    backend, engine and time); changing the mode, moving the light, Restore: each marks it out
    of date with the reason; putting the mode back makes it current again; a saved file keeps a
    current result, a file whose result's files are gone opens without it."""
    result, _ = run(tab(r'''
        import os, shutil, sys
        from phong_study import last_result
        scene = standard_scene()
        st = scene.phong_study
        st.output_dir = os.path.join(sys.argv[1], "out")
        blend = os.path.join(sys.argv[1], "study.blend")
        study_sphere()
        sphere = bpy.data.objects["Sphere"]
        seen = {"none": labels(ui.PHONG_PT_viewport_result, sphere)}
        seen["verify"] = call(bpy.ops.phong.verify)
        seen["after_verify"] = {"kind": st.result_kind, "passed": st.passed,
                                "summary": st.summary, "mode": st.last_mode,
                                "stale": last_result.stale_reason(scene)}
        call(bpy.ops.phong.set_mode, mode="FLAT")
        seen["verify_flat"] = last_result.stale_reason(scene)
        seen["flat_panel"] = labels(ui.PHONG_PT_viewport_result, sphere)
        seen["render"] = call(bpy.ops.phong.render_study)
        seen["after_render"] = {"kind": st.result_kind, "passed": st.passed,
                                "summary": st.summary, "report": st.report_path,
                                "render": st.render_path, "mode": st.last_mode,
                                "when": st.result_when, "time": st.render_time,
                                "stale": last_result.stale_reason(scene)}
        seen["render_panel"] = labels(ui.PHONG_PT_viewport_result, sphere)
        seen["render_ops"] = [t for kind, t in drawn(ui.PHONG_PT_viewport_result, sphere)
                              if kind == "op"]
        call(bpy.ops.phong.set_mode, mode="GOURAUD")
        seen["mode_changed"] = last_result.stale_reason(scene)
        call(bpy.ops.phong.set_mode, mode="FLAT")
        seen["mode_back"] = last_result.stale_reason(scene)
        sphere.active_material.phong_study.exponent = 7.0
        seen["material_changed"] = last_result.stale_reason(scene)
        sphere.active_material.phong_study.exponent = 32.0
        lamp = bpy.data.objects["Lamp"]
        lamp.location.x += 0.5
        seen["light_moved"] = last_result.stale_reason(scene)
        lamp.location.x -= 0.5
        st.engine = "EEVEE"
        seen["engine_changed"] = last_result.stale_reason(scene)
        st.engine = "CYCLES"
        seen["current_again"] = last_result.stale_reason(scene)
        bpy.ops.wm.save_as_mainfile(filepath=blend)
        bpy.ops.wm.open_mainfile(filepath=blend)
        scene = bpy.context.scene
        seen["reopened"] = {"has": scene.phong_study.has_result,
                            "stale": last_result.stale_reason(scene)}
        select("Sphere")
        call(bpy.ops.phong.restore)
        seen["restored"] = last_result.stale_reason(scene)
        seen["restored_panel"] = labels(ui.PHONG_PT_viewport_result, None)
        bpy.ops.wm.save_mainfile()
        shutil.rmtree(os.path.join(sys.argv[1], "out"))
        bpy.ops.wm.open_mainfile(filepath=blend)
        seen["files_gone"] = bpy.context.scene.phong_study.has_result
        emit(seen)
    '''), tmp_path, args=[str(tmp_path)])
    assert result["none"] == ["No run yet"]
    assert result["verify"] == [["FINISHED"], None]
    v = result["after_verify"]
    assert v["kind"] == "Verify" and v["passed"] and v["summary"].startswith("PASS"), v
    assert v["mode"] == "Verify · Phong · Nodes · Cycles" and v["stale"] is None, v
    assert result["verify_flat"] == "The mode is Flat now"
    assert result["flat_panel"][0].startswith("Out of date: The mode is Flat"), (
        result["flat_panel"])
    assert result["render"] == [["FINISHED"], None]
    r = result["after_render"]
    # The Render Study's own run: no verdict of the Verify before it beside its render time.
    assert r["kind"] == "Render Study" and r["summary"] == "" and r["report"] == "", r
    assert not r["passed"] and r["time"] > 0 and r["stale"] is None, r
    assert r["mode"] == "Render Study · Flat · Nodes · Cycles", r
    assert r["render"].endswith(os.path.join("render", "render.exr")), r
    assert len(r["when"]) == len("2026-12-18 10:21"), r
    panel = " ".join(result["render_panel"])
    assert "PASS" not in panel and "Max error" not in panel and "Render Study" in panel, panel
    assert result["render_ops"] == ["phong.open_folder", "phong.copy_path"]
    assert result["mode_changed"] == "The mode is Gouraud now"
    assert result["mode_back"] is None
    assert result["material_changed"] == "The study material changed"
    assert result["light_moved"] == "The scene changed"
    assert result["engine_changed"] == "The engine is EEVEE now"
    assert result["current_again"] is None
    assert result["reopened"] == {"has": True, "stale": None}
    assert result["restored"] == "No study object now"
    assert result["restored_panel"][0] == "Out of date: No study object now."
    assert result["files_gone"] is False


def test_each_refusal_is_its_own_report(tmp_path):
    """Two objects refused: two reports (one thought each in Blender's popup and Info
    editor), not one line with both joined by ';'."""
    result, _ = run(r'''
        standard_scene()
        link(bpy.data.objects.new("Empty", None))
        curve = link(bpy.data.objects.new("Curve", bpy.data.curves.new("Curve", "CURVE")))
        select("Empty", "Curve")
        emit({"apply": call(bpy.ops.phong.apply_study)})
    ''', tmp_path)
    res, err = result["apply"]
    lines = err.strip().splitlines()
    assert res is None and len(lines) == 2, err
    assert all(line.startswith("Error: ") and ";" not in line.split(":", 2)[1]
               for line in lines), lines
    assert any("'Empty'" in line for line in lines) and any("'Curve'" in line for line in lines)
