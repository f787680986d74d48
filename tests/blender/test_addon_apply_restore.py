"""Apply → Restore leaves materials, slot links, assignments, node trees and modifiers exactly
as they were; Apply twice is idempotent; Restore after the user's own edits does the right
thing and says what it did."""

import pytest
from addon_harness import run

pytestmark = [pytest.mark.blender]


def test_apply_then_restore_is_exact_in_every_mode(tmp_path):
    result, _ = run(r'''
        scene = standard_scene()
        before = fingerprint()
        twin2_before = before["objects"]["Twin2"]
        out = {"modes": {}}
        targets = ("Sphere", "Box", "Bare", "Twin1")
        for mode in ("PHONG", "FLAT", "GOURAUD"):
            select(*targets)
            first = call(bpy.ops.phong.apply_study)
            call(bpy.ops.phong.set_mode, mode=mode)
            applied = fingerprint()
            again = call(bpy.ops.phong.apply_study)
            applied_again = fingerprint()
            slots = {n: [[s.link, s.material.name if s.material else None]
                         for s in bpy.data.objects[n].material_slots] for n in targets}
            diffuse = {m.name: list(m.phong_study.diffuse) for m in bpy.data.materials
                       if m.phong_study.is_study}
            restored = call(bpy.ops.phong.restore)
            select()
            out["modes"][mode] = {
                "first": first, "again": again, "restored": restored,
                "idempotent": diff(applied, applied_again),
                "twin2_untouched": applied["objects"]["Twin2"] == twin2_before,
                "slots": slots, "diffuse": diffuse,
                "modifiers": {n: [m[0] for m in applied["objects"][n]["modifiers"]]
                              for n in targets},
                "after": diff(before, fingerprint()),
            }
        emit(out)
    ''', tmp_path)
    for mode, r in result["modes"].items():
        assert r["first"] == [["FINISHED"], None], mode
        assert r["again"] == [["FINISHED"], None], mode
        assert r["restored"] == [["FINISHED"], None], mode
        assert r["after"] == [], (mode, r["after"])
        assert r["idempotent"] == [], (mode, r["idempotent"])
        assert r["twin2_untouched"], mode
        # Every slot shows a study material at the object level, one per original.
        assert r["slots"]["Sphere"] == [["OBJECT", "Red · Phong Study"]]
        assert r["slots"]["Box"] == [["OBJECT", "Blue · Phong Study"],
                                     ["OBJECT", "Gold · Phong Study"]]
        assert r["slots"]["Bare"] == [["OBJECT", "Phong Study"]]
        # k_d starts from the original's Principled Base Color, else its viewport colour.
        assert r["diffuse"]["Red · Phong Study"] == pytest.approx([0.8, 0.1, 0.1], abs=1e-6)
        assert r["diffuse"]["Blue · Phong Study"] == pytest.approx([0.1, 0.2, 0.9], abs=1e-6)
        assert r["diffuse"]["Phong Study"] == pytest.approx([0.8, 0.8, 0.8], abs=1e-6)
        # The user's own modifier stays first and untouched.
        assert r["modifiers"]["Box"][0] == "Subdivision"
    # Flat and Gouraud need the builders' geometry modifier; Restore took it away again.
    assert "Phong Study" in result["modes"]["FLAT"]["modifiers"]["Sphere"]


def test_gold_viewport_colour_is_the_diffuse_where_there_is_no_principled(tmp_path):
    result, _ = run(r'''
        standard_scene()
        select("Box")
        call(bpy.ops.phong.apply_study)
        gold = bpy.data.materials["Gold"]
        from phong_study import study
        emit({"diffuse": list(bpy.data.materials["Gold · Phong Study"].phong_study.diffuse),
              "expected": list(study.base_colour(gold)),
              "principled": gold.node_tree is not None
                            and "Principled BSDF" in gold.node_tree.nodes})
        call(bpy.ops.phong.restore)
    ''', tmp_path)
    assert result["diffuse"] == pytest.approx(result["expected"], abs=1e-6)
    if not result["principled"]:  # 4.5: a new material has no node tree
        assert result["diffuse"] == pytest.approx([1.0, 0.8, 0.2], abs=1e-6)


def test_restore_after_the_user_edited_reassigned_or_deleted_an_original(tmp_path):
    result, stdout = run(r'''
        standard_scene()
        select("Sphere", "Box", "Twin1")
        call(bpy.ops.phong.apply_study)
        # Edited: the user changes Red while the study is on; kept, with their edit.
        red = bpy.data.materials["Red"]
        red.node_tree.nodes["Principled BSDF"].inputs["Roughness"].default_value = 0.123
        # Deleted: Blue is removed outright; its slot keeps the study material.
        bpy.data.materials.remove(bpy.data.materials["Blue"])
        # Reassigned: the user put another material in Twin1's slot; that choice stays.
        other = new_material("Other", base=(0.3, 0.3, 0.3))
        bpy.data.objects["Twin1"].material_slots[0].material = other
        res = call(bpy.ops.phong.restore)
        slots = {n: [[s.link, s.material.name if s.material else None]
                     for s in bpy.data.objects[n].material_slots]
                 for n in ("Sphere", "Box", "Twin1")}
        emit({"res": res, "slots": slots,
              "roughness": red.node_tree.nodes["Principled BSDF"].inputs["Roughness"]
                           .default_value,
              "applied": [bpy.data.objects[n].phong_study.applied
                          for n in ("Sphere", "Box", "Twin1")],
              "shared_mesh": [m.name for m in bpy.data.meshes["SharedMesh"].materials]})
    ''', tmp_path)
    assert result["res"] == [["FINISHED"], None]
    assert result["slots"]["Sphere"] == [["DATA", "Red"]]
    assert result["roughness"] == pytest.approx(0.123)
    assert result["slots"]["Box"] == [["OBJECT", "Blue · Phong Study"], ["OBJECT", "Gold"]]
    assert result["slots"]["Twin1"] == [["OBJECT", "Other"]]
    assert result["shared_mesh"] == ["Shared"]  # the mesh's own material was never touched
    assert result["applied"] == [False, False, False]
    assert "'Red' was edited after Apply; restored it with your edits" in stdout
    assert "its material 'Blue' was deleted after Apply" in stdout
    assert "now holds 'Other', assigned after Apply: kept it" in stdout


def test_originals_survive_save_and_reload_while_the_study_is_on(tmp_path):
    # Gold is used only at Box's object level; while the study replaces it, the remembered
    # pointer is its user, so saving (which drops zero-user data) must not lose it.
    result, _ = run(r'''
        import sys
        path = sys.argv[1]
        standard_scene()
        before = fingerprint()
        select("Box")
        call(bpy.ops.phong.apply_study)
        gold_users = bpy.data.materials["Gold"].users
        bpy.ops.wm.save_as_mainfile(filepath=path)
        bpy.ops.wm.open_mainfile(filepath=path)
        select("Box")
        res = call(bpy.ops.phong.restore)
        after = fingerprint()
        # The reload resets selection and users of the file itself; compare what matters.
        d = [p for p in diff(before, after) if "/selected" not in p and "/users" not in p]
        emit({"gold_users": gold_users, "res": res, "diff": d,
              "box": [[s.link, s.material.name] for s in bpy.data.objects["Box"].material_slots]})
    ''', tmp_path, args=[str(tmp_path / "saved.blend")])
    assert result["gold_users"] >= 1
    assert result["res"] == [["FINISHED"], None]
    assert result["box"] == [["DATA", "Blue"], ["OBJECT", "Gold"]]
    assert result["diff"] == []
