"""The extension as a user installs it: the zip from tools/build_extension.py, installed by
Blender's own installer, enabled on the next start, and what this Blender offers it."""

import json

import pytest
from conftest import emitted

pytestmark = [pytest.mark.real_blender, pytest.mark.slow]

PROBE = r"""
import bpy, importlib.util, json, sys
name = next((m for m in sys.modules if m.startswith("bl_ext.") and m.endswith(".phong_study")),
            None)
env = sys.modules[name + ".environment"] if name else None
if env is None and name:
    import importlib
    env = importlib.import_module(name + ".environment")
spec = importlib.util.find_spec("OpenImageIO")
core = importlib.util.find_spec("blender_phong")
print("PHONG_RESULT " + json.dumps({
    "module": name,
    "operators": sorted(op for op in dir(bpy.ops.phong)),
    "panels": sorted(c for c in dir(bpy.types) if c.startswith("PHONG_PT_")),
    "version": bpy.app.version_string,
    "python": sys.executable,
    "osl_build": bpy.app.build_options.cycles_osl,
    "osl_reason": env.osl_unavailable_reason() if env else "no add-on",
    "oiio_problem": env.openimageio_problem() if env else "no add-on",
    "oiio": spec.origin if spec else None,
    "core": core.origin if core else None,
    "bpy_module": env.is_bpy_module() if env else None,
}))
"""


@pytest.fixture(scope="module")
def probe(real):
    proc = real.blender(["--background", "--python-expr", PROBE])
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc, emitted(proc.stdout)


def test_installed_zip_is_enabled_on_the_next_start(real, probe):
    proc, result = probe
    assert result["module"] == "bl_ext.user_default.phong_study"
    assert {"apply_study", "restore", "set_mode", "render_study", "render_comparison",
            "verify"} <= set(result["operators"])
    assert "PHONG_PT_viewport" in result["panels"] and "PHONG_PT_material" in result["panels"]
    # The evaluator travels in the zip as a wheel, unpacked into the extensions' site-packages.
    assert "/extensions/.local/lib/python" in result["core"], result["core"]
    assert (real.user / "extensions" / "user_default" / "phong_study" /
            "blender_manifest.toml").is_file()
    # A clean start: no traceback from Blender's own extension module or from ours.
    assert "Traceback" not in proc.stderr + proc.stdout, proc.stderr[-3000:]


def test_what_this_blender_offers_is_read_not_guessed(probe):
    _, result = probe
    assert result["bpy_module"] is False
    # Its OpenImageIO is wherever its Python finds it (Debian: /usr/lib/python3/dist-packages),
    # and that is accepted: only bpy-as-a-module's clash is refused.
    assert result["oiio"] is not None and result["oiio_problem"] is None, result
    # OSL: the reason is given exactly when this Blender has no OSL.
    assert (result["osl_reason"] is None) == result["osl_build"], result
    if not result["osl_build"]:
        assert "without OSL" in result["osl_reason"]
    print(json.dumps(result, indent=1))
