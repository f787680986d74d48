"""The compiled kernels as a user gets them: the platform zip (``tools/build_extension.py
--platform linux-x64 --python <this Blender's>``) installed by Blender's own installer, then Verify
clicked as a script clicks it. Its evaluator child (this Blender's Python, the extension's
folder on its path) must run the numba path, say so in its report, and PASS.

The scene is large enough that the default ``auto`` mode loads the kernels (blender_phong.accel:
``AUTO_WORK``), so nothing here forces them on."""

import json
import sys
from pathlib import Path

import pytest
from conftest import REPO, emitted

pytestmark = [pytest.mark.real_blender, pytest.mark.slow]

#: 1280x800 pixels and ~20k triangles: above accel.AUTO_WORK, quick to render in Cycles.
SIZE = (1280, 800)

CLICK = r"""
import glob, json, os, subprocess, sys
import bpy
from bl_ext.user_default.phong_study import scene_import, verify
from blender_phong.scene import Scene

scene_path, out = sys.argv[sys.argv.index("--") + 1:]
bpy.ops.wm.read_homefile(use_empty=True)  # keeps the extension on (factory settings would not)
scene = bpy.context.scene
scene_import.import_scene(Scene.load(scene_path), scene, "NODES")
scene.phong_study.output_dir = out
res = sorted(bpy.ops.phong.verify())
st = scene.phong_study
site = glob.glob(os.path.join(bpy.utils.user_resource("EXTENSIONS"), ".local", "lib",
                              "python*", "site-packages", "*"))
cache = bpy.utils.extension_path_user("bl_ext.user_default.phong_study", path="numba-cache")
# what numpy in Verify's child does with big arrays: huge-page advice or not
advice = subprocess.run([verify.eval_python(), "-c", "import numpy; from numpy._core import "
                         "multiarray as m; print(m._get_madvise_hugepage())"],
                        env=verify.child_env(), capture_output=True, text=True)
print("PHONG_RESULT " + json.dumps({
    "res": res, "passed": st.passed, "summary": st.summary,
    "report": bpy.path.abspath(st.report_path),
    "hugepage_advice": advice.stdout.strip() or advice.stderr[-500:],
    "site": sorted(os.path.basename(p) for p in site),
    "cache": sorted(os.path.relpath(os.path.join(d, f), cache)
                    for d, _, fs in os.walk(cache) for f in fs)}))
"""


@pytest.fixture(scope="module")
def accel_install(real):
    python = real.rb.python_version()
    zip_path, env, install = real.rb.install_extension(
        ("--platform", "linux-x64", "--python", python), user="user-accel")
    assert install.returncode == 0 and "Installed" in install.stdout, (install.stdout[-2000:],
                                                                      install.stderr[-2000:])
    return python, zip_path, env


def test_the_platform_zip_carries_numba_for_this_blenders_python(accel_install):
    import zipfile

    python, zip_path, _ = accel_install
    assert zip_path.name.endswith("-linux_x64.zip")
    tag = "cp" + python.replace(".", "")
    with zipfile.ZipFile(zip_path) as zf:
        wheels = [n for n in zf.namelist() if n.endswith(".whl")]
    assert any(n.startswith(f"wheels/numba-0.68.1-{tag}-") for n in wheels), wheels
    assert any(n.startswith(f"wheels/llvmlite-0.50.0-{tag}-") for n in wheels), wheels


def test_verify_runs_the_compiled_kernels_and_passes(real, accel_install):
    from blender_phong import backend as backends

    _, _, env = accel_install
    sys.path.insert(0, str(REPO / "benchmarks"))
    from bench_evaluator import sphere_scene

    w, h = SIZE
    sc = sphere_scene(20000, w, h, 2, "phong")
    assert w * h + backends.TRIANGLE_WORK * len(sc.objects[0].triangles) >= backends.AUTO_WORK
    folder = real.folder("accel")
    sc.save(folder / "scene.json")
    out = folder / "study"
    proc = real.rb.run([real.rb.blender, "--background", "--python-expr", CLICK, "--",
                        real.path(folder / "scene.json"), real.path(out)], env=env,
                       timeout=1800)
    result = emitted(proc.stdout)
    assert proc.returncode == 0 and result is not None, (proc.stdout[-3000:],
                                                         proc.stderr[-3000:])
    # Blender's installer unpacked the wheels of this Python beside blender_phong
    assert {"blender_phong", "numba", "llvmlite"} <= set(result["site"]), result["site"]
    assert result["res"] == ["FINISHED"] and result["passed"], result["summary"]
    report = json.loads(real.rb.host(result["report"]).read_text())
    assert report["evaluator"].startswith("numba 0.68.1"), report["evaluator"]
    assert report["passed"] is True
    assert f"evaluator: {report['evaluator']}" in proc.stdout  # the operator's own report line
    # numba's cache went to the extension's user folder, not beside the installed wheels
    assert any(name.endswith(".nbi") for name in result["cache"]), result["cache"]
    assert Path(result["report"]).name == "report.json"
    # the child's numpy gives no huge-page advice (a fresh process's first touch of 2 MB pages
    # cost seconds in the kernel: docs/performance.md, "Inside Blender")
    assert result["hugepage_advice"] == "False", result["hugepage_advice"]
