"""Every panel's draw() runs against a recording layout, in every state it has a branch for,
and every property path and operator it names exists on the real data."""

import pytest
from addon_harness import run

pytestmark = [pytest.mark.blender]

SCRIPT = r'''
from types import SimpleNamespace
from phong_study import ui


class Recorder:
    """Stands in for UILayout: records prop() and operator() calls, allows layout flags."""

    def __init__(self, log):
        self._log = log

    def _child(self, *args, **kw):
        return Recorder(self._log)

    row = column = box = split = column_flow = grid_flow = _child

    def prop(self, data, path, **kw):
        self._log.append(("prop", data, path, kw))

    def prop_enum(self, data, path, value, **kw):
        self._log.append(("prop", data, path, kw))
        items = data.bl_rna.properties[path].enum_items.keys() \
            if path in data.bl_rna.properties else ()
        if value not in items:
            self._log.append(("label", f"BAD ENUM {path}={value}", {}))

    def progress(self, **kw):
        self._log.append(("label", kw.get("text", ""), {}))

    def operator(self, idname, **kw):
        op = OperatorRecord(idname)
        self._log.append(("op", op, kw))
        return op

    def label(self, **kw):
        self._log.append(("label", kw.get("text", ""), kw))

    def separator(self, **kw):
        pass


class OperatorRecord:
    def __init__(self, idname):
        object.__setattr__(self, "idname", idname)
        object.__setattr__(self, "props", {})

    def __setattr__(self, name, value):
        self.props[name] = value


ICONS = set(bpy.types.UILayout.bl_rna.functions["label"].parameters["icon"].enum_items.keys())


def check(log, panel, problems):
    for entry in log:
        kind = entry[0]
        kw = entry[-1]
        icon = kw.get("icon")
        if icon is not None and icon not in ICONS:
            problems.append(f"{panel}: unknown icon {icon}")
        if kind == "label" and entry[1].startswith("BAD ENUM"):
            problems.append(f"{panel}: {entry[1]}")
        if kind == "prop":
            _, data, path, _ = entry
            if path not in data.bl_rna.properties:
                problems.append(f"{panel}: {type(data).__name__} has no property {path!r}")
            else:
                getattr(data, path)
        elif kind == "op":
            op = entry[1]
            module, name = op.idname.split(".")
            cls_name = f"{module.upper()}_OT_{name}"
            rna = getattr(bpy.types, cls_name, None)
            if rna is None:
                problems.append(f"{panel}: operator {op.idname} is not registered")
                continue
            props = getattr(bpy.ops, module).__getattr__(name).get_rna_type().properties
            for key, value in op.props.items():
                if key not in props:
                    problems.append(f"{panel}: {op.idname} has no property {key!r}")
                elif props[key].type == "ENUM" and value not in props[key].enum_items.keys():
                    problems.append(f"{panel}: {op.idname}.{key} = {value!r} is not an item")


def draw(cls, ctx, problems, drawn):
    if hasattr(cls, "poll") and not cls.poll(ctx):
        return
    log = []
    cls.draw(SimpleNamespace(layout=Recorder(log)), ctx)
    check(log, cls.__name__, problems)
    drawn.setdefault(cls.__name__, 0)
    drawn[cls.__name__] += 1
    return log


scene = standard_scene()
area = light("Area", "AREA", (0.0, 0.0, 3.0))
problems, drawn, states = [], {}, []


def context(ob, material=None, light_data=None):
    return SimpleNamespace(scene=scene, object=ob, material=material, light=light_data,
                           window_manager=bpy.context.window_manager,
                           selected_objects=[ob] if ob else [])


def draw_all(ob, material=None, light_data=None):
    for cls in ui.classes:
        draw(cls, context(ob, material, light_data), problems, drawn)


sphere = bpy.data.objects["Sphere"]
# 1. nothing applied: a user material, an empty-handed viewport, the three light kinds.
draw_all(sphere, sphere.active_material)
draw_all(None)
for name in ("Lamp", "Sun", "Area"):
    ob = bpy.data.objects[name]
    draw_all(ob, None, ob.data)
# 2. the study applied: study material, its settings, restore.
select("Sphere")
bpy.ops.phong.apply_study()
draw_all(sphere, sphere.active_material)
bpy.data.objects["Lamp"].data.phong_study.use_attenuation = True
draw_all(bpy.data.objects["Lamp"], None, bpy.data.objects["Lamp"].data)
# 3. a verify result, a failed one, a comparison, a custom tolerance.
st = scene.phong_study
st.has_result, st.passed, st.max_error, st.within_share = True, True, 3e-5, 0.998
st.comparison_path = "/tmp/x.png"
draw_all(sphere, sphere.active_material)
st.passed, st.use_engine_tolerance = False, False
st.summary = "FAIL: only 97.9% of the object's pixels could be judged, 99% needed"
bpy.context.window_manager.phong_study.task = "Verify"  # a long operation running
draw_all(sphere, sphere.active_material)
bpy.context.window_manager.phong_study.task = ""
bpy.context.window_manager.phong_study.notice = "Verify cancelled (Rendering): nothing was written"
draw_all(sphere, sphere.active_material)  # the notice an Esc leaves under the buttons
bpy.ops.phong.restore()
emit({"problems": problems, "drawn": drawn,
      "panels": [c.__name__ for c in ui.classes]})
'''


def test_every_panel_draws_and_names_only_existing_properties(tmp_path):
    result, _ = run(SCRIPT, tmp_path)
    assert result["problems"] == []
    # Every panel was drawn at least once, the viewport ones in each of the four states.
    assert set(result["drawn"]) == set(result["panels"])
    assert result["drawn"]["PHONG_PT_viewport_result"] >= 4
    assert result["drawn"]["PHONG_PT_light"] >= 4


def test_panels_sit_where_the_issue_asks(tmp_path):
    result, _ = run(r'''
        from phong_study import ui
        emit({c.__name__: [c.bl_space_type, c.bl_region_type, getattr(c, "bl_context", ""),
                           getattr(c, "bl_category", ""), c.bl_label] for c in ui.classes})
    ''', tmp_path)
    assert result["PHONG_PT_material"][:3] == ["PROPERTIES", "WINDOW", "material"]
    assert result["PHONG_PT_material"][4] == "Phong Study"
    assert result["PHONG_PT_light"][:3] == ["PROPERTIES", "WINDOW", "data"]
    assert result["PHONG_PT_viewport"][:2] == ["VIEW_3D", "UI"]
    assert result["PHONG_PT_viewport"][3] == "Phong"
