"""No stray files from the UI (docs/bad-input.md, "Round two"): a Render Study, Render Comparison
or Verify that fails
or is cancelled leaves the user's output folder exactly as it was: no new folder when there was
none, an earlier result byte for byte when there was one.

The failure is a real render whose files are all written, then a write that fails (the disk
full as the last file goes out): ``render.render_study`` wrapped to raise ``OSError`` after it
returns, on the call that ``fail_on`` names. The cancel is Esc's own path: the operator's step
generator closed between two steps, as ``modal`` closes it.
"""

import pytest
from addon_harness import run

pytestmark = [pytest.mark.blender]

SCRIPT = r'''
import errno, hashlib, os, sys
from phong_study import operators, render

tmp = sys.argv[1]
scene = standard_scene()
study_sphere()
st = scene.phong_study

real_render = render.render_study
fail_on = {"call": None}
calls = {"n": 0}


def failing_render(*args, **kwargs):
    result = real_render(*args, **kwargs)  # every file of the render is written
    calls["n"] += 1
    if calls["n"] == fail_on["call"]:
        raise OSError(errno.ENOSPC, "No space left on device")
    return result


render.render_study = failing_render


def tree(top):
    """Every folder and file below ``top``: (sha256, mtime in ns) of each file."""
    found = {}
    for folder, dirs, files in os.walk(top):
        for d in dirs:
            found[os.path.relpath(os.path.join(folder, d), top) + "/"] = "folder"
        for f in files:
            path = os.path.join(folder, f)
            with open(path, "rb") as fh:
                digest = hashlib.sha256(fh.read()).hexdigest()
            found[os.path.relpath(path, top)] = [digest, os.stat(path).st_mtime_ns]
    return found


def children():
    """This Blender's live child processes (Verify's evaluator child among them)."""
    me, found = os.getpid(), []
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            with open(f"/proc/{pid}/stat") as fh:
                state, ppid = fh.read().rsplit(")", 1)[1].split()[:2]
        except OSError:
            continue
        if int(ppid) == me and state != "Z":
            found.append(int(pid))
    return found


def attempt(op, output_dir, call_that_fails):
    st.output_dir = output_dir
    before = tree(tmp)
    fail_on["call"], calls["n"] = call_that_fails, 0
    res, err = call(op)
    fail_on["call"] = None
    after = tree(tmp)
    return {"res": res, "err": err, "calls": calls["n"], "children": children(),
            "new": sorted(set(after) - set(before)),
            "gone": sorted(set(before) - set(after)),
            "changed": sorted(k for k in before if k in after and before[k] != after[k])}


def cancel(op_class, output_dir, steps_before_esc):
    """The operator's own steps, closed between two of them as its modal() does on Esc (a
    plain class with the operator's steps: bpy makes operator instances only to run them)."""
    st.output_dir = output_dir
    before = tree(tmp)
    esc = type("Esc", (operators._SteppedOperator,), {
        "subdir": op_class.subdir, "verifies": op_class.verifies,
        "_steps_of": op_class._steps_of, "report": lambda self, *args: None})()
    steps = esc._start(bpy.context)
    done = [next(steps) for _ in range(steps_before_esc)]
    during = children()
    steps.close()
    after = tree(tmp)
    return {"steps": [list(d) for d in done], "children_before_esc": during,
            "children": children(), "new": sorted(set(after) - set(before)),
            "gone": sorted(set(before) - set(after)),
            "changed": sorted(k for k in before if k in after and before[k] != after[k])}


R, C, V = bpy.ops.phong.render_study, bpy.ops.phong.render_comparison, bpy.ops.phong.verify
fresh = os.path.join(tmp, "new", "study")  # neither folder exists yet
kept = os.path.join(tmp, "kept")
results = {
    "render_fresh": attempt(R, fresh, 1),
    "comparison_fresh": attempt(C, fresh, 2),  # Gouraud, after Flat was rendered
    "verify_fresh": attempt(V, fresh, 1),
    "esc_comparison_fresh": cancel(operators.PHONG_OT_render_comparison, fresh, 2),
    "esc_verify_fresh": cancel(operators.PHONG_OT_verify, fresh, 2),
}
# An earlier study in the folder, then the same failures over it.
results["render_ok"] = attempt(R, kept, None)
results["comparison_ok"] = attempt(C, kept, None)
results["render_over"] = attempt(R, kept, 1)
results["comparison_over"] = attempt(C, kept, 3)  # Phong, the last of the three
results["esc_comparison_over"] = cancel(operators.PHONG_OT_render_comparison, kept, 3)
render.render_study = real_render
emit(results)
'''


def test_a_failed_or_cancelled_render_leaves_the_folder_as_it_was(tmp_path):
    result, _ = run(SCRIPT, tmp_path, args=[str(tmp_path)])
    for name in ("render_fresh", "comparison_fresh", "verify_fresh"):
        r = result[name]
        assert r["res"] is None and "No space left on device" in r["err"], (name, r)
        assert r["calls"] >= 1, (name, r)  # the render ran and wrote its files
        assert r["new"] == [] and r["gone"] == [] and r["changed"] == [], (name, r)
        assert r["children"] == [], (name, r)  # Verify's evaluator child ended with it
    assert result["comparison_fresh"]["calls"] == 2
    for name, steps in (("esc_comparison_fresh", 2), ("esc_verify_fresh", 2),
                        ("esc_comparison_over", 3)):
        r = result[name]
        assert len(r["steps"]) == steps, (name, r)  # the renders before the Esc did run
        assert r["new"] == [] and r["gone"] == [] and r["changed"] == [], (name, r)
        assert r["children"] == [], (name, r)
    # Verify's evaluator child was started before its render (it imports while Blender
    # renders) and waited for its folder when Esc came; Esc ended it.
    assert len(result["esc_verify_fresh"]["children_before_esc"]) == 1, result["esc_verify_fresh"]
    # The successful runs write where they always did, and nothing else.
    for name in ("render_ok", "comparison_ok"):
        assert result[name]["res"] == ["FINISHED"] and result[name]["err"] is None, result[name]
    assert {"kept/", "kept/render/", "kept/render/render.exr", "kept/render/scene.json",
            "kept/render/scene.npz", "kept/render/render.json"} == set(
                result["render_ok"]["new"])
    assert {"kept/comparison.png", "kept/comparison/flat/render.exr",
            "kept/comparison/gouraud/render.exr", "kept/comparison/phong/render.exr"} <= set(
                result["comparison_ok"]["new"])
    assert not any(".phong_study-partial-" in p for p in result["comparison_ok"]["new"])
    for name in ("render_over", "comparison_over"):
        r = result[name]
        assert r["res"] is None and "No space left on device" in r["err"], (name, r)
        assert r["new"] == [] and r["gone"] == [] and r["changed"] == [], (name, r)
    assert result["comparison_over"]["calls"] == 3
