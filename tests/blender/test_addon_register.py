"""Registering and unregistering the add-on, twice, leaves no class or property behind."""

import ast
from pathlib import Path

import pytest
from addon_harness import run

ADDON = Path(__file__).resolve().parents[2] / "addon"

#: The ID types the add-on attaches a PointerProperty to, and the attribute name.
ATTACHED = ("Material", "Light", "Scene", "Object")


def test_every_import_inside_the_addon_is_relative():
    # Blender installs the extension as bl_ext.<repo>.phong_study, so an absolute
    # `phong_study` import would load a second copy (or nothing) there.
    offenders = []
    for path in sorted(ADDON.rglob("*.py")):
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            offenders += [f"{path.name}: {n}" for n in names if n.split(".")[0] == "phong_study"]
    assert offenders == []


@pytest.mark.blender
def test_register_unregister_twice_leaves_nothing_behind(tmp_path):
    result, _ = run(f'''
        import phong_study
        from phong_study import operators, properties, ui
        phong_study.unregister()  # the prelude registered it; start from a clean slate
        ATTACHED = {ATTACHED!r}

        classes = [c for m in (properties, operators, ui) for c in m.classes]

        def state():
            return {{
                "registered": sorted(c.__name__ for c in classes if c.is_registered),
                "types": sorted(n for n in dir(bpy.types) if n.startswith("PHONG_")),
                "props": {{t: sorted(getattr(bpy.types, t).bl_rna.properties.keys())
                          for t in ATTACHED}},
                "attrs": {{t: hasattr(getattr(bpy.types, t), "phong_study") for t in ATTACHED}},
                "ops": sorted(n for n in dir(bpy.ops.phong) if not n.startswith("_")
                              and hasattr(bpy.types, "PHONG_OT_" + n)),
            }}

        before = state()
        rounds = []
        for _ in range(2):
            phong_study.register()
            rounds.append(state())
            phong_study.unregister()
            rounds.append(state())
        emit({{"before": before, "rounds": rounds, "classes": [c.__name__ for c in classes]}})
    ''', tmp_path)
    before, rounds, classes = result["before"], result["rounds"], result["classes"]
    assert before["types"] == [] and before["registered"] == []
    assert not any(before["attrs"].values())
    registered, unregistered = rounds[0::2], rounds[1::2]
    for state in registered:
        # Every class of every module is registered, and each ID type got its pointer.
        assert state["registered"] == sorted(classes)
        assert {c for c in classes if "_OT_" in c or "_PT_" in c} <= set(state["types"])
        assert all(state["attrs"].values())
        for t in ATTACHED:
            assert "phong_study" in state["props"][t]
        assert {"apply_study", "restore", "render_study", "render_comparison",
                "verify", "set_mode"} <= set(state["ops"])
    for state in unregistered:
        assert state == before


@pytest.mark.blender
def test_every_module_registers_its_own_classes_in_order(tmp_path):
    result, _ = run('''
        from phong_study import operators, properties, ui
        out = {}
        for m in (properties, operators, ui):
            out[m.__name__] = {
                "classes": isinstance(m.classes, tuple) and len(m.classes) > 0,
                "register": callable(m.register) and callable(m.unregister),
            }
        # Sub-panels come after their parents, nested groups before their holders.
        names = [c.__name__ for c in ui.classes]
        parents_first = all(names.index(c.bl_parent_id) < names.index(c.__name__)
                            for c in ui.classes if getattr(c, "bl_parent_id", ""))
        emit({"modules": out, "parents_first": parents_first,
              "docs": all(c.__doc__ and c.__doc__.strip() for c in operators.classes),
              # Open Folder and Copy Path change no data: no undo step (test_nothing_lost)
              "undo": all({"REGISTER", "UNDO"} <= set(c.bl_options) for c in operators.classes
                          if c.bl_idname not in ("phong.open_folder", "phong.copy_path")),
              "names": all(c.__name__.startswith("PHONG_OT_") for c in operators.classes)})
    ''', tmp_path)
    assert all(v["classes"] and v["register"] for v in result["modules"].values())
    assert result["parents_first"] and result["docs"] and result["undo"] and result["names"]
