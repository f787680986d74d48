"""The installable extension: manifest fields, zip layout, the bundled wheel, Blender's own
validator, and a real install into a throw-away Blender user folder."""

import os
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest
from addon_harness import run

ROOT = Path(__file__).resolve().parents[2]


def _build(out: Path) -> Path:
    proc = subprocess.run([sys.executable, "-m", "tools.build_extension", "--output-dir",
                           str(out)], cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return Path(proc.stdout.strip())


def test_manifest_fields():
    with open(ROOT / "addon" / "blender_manifest.toml", "rb") as fh:
        m = tomllib.load(fh)
    assert m["schema_version"] == "1.0.0"
    assert m["id"] == "phong_study" and m["name"] == "Phong Study"
    assert m["type"] == "add-on"
    assert m["blender_version_min"] == "4.5.0"
    assert m["license"] == ["SPDX:GPL-3.0-or-later"]
    assert m["permissions"]["files"].startswith("Writes study renders")
    assert len(m["permissions"]["files"]) <= 64  # Blender's validator limit
    with open(ROOT / "pyproject.toml", "rb") as fh:
        version = tomllib.load(fh)["project"]["version"]
    assert m["wheels"] == [f"./wheels/blender_phong-{version}-py3-none-any.whl"]


@pytest.mark.blender  # Blender's validator comes with the bpy wheel
def test_zip_layout_wheel_and_blender_validator(tmp_path):
    target = _build(tmp_path)  # build_extension runs blender_ext.py validate itself
    with zipfile.ZipFile(target) as zf:
        names = zf.namelist()
        wheel_name = next(n for n in names if n.startswith("wheels/"))
        wheel = zipfile.ZipFile(zf.open(wheel_name))
    assert "blender_manifest.toml" in names and "__init__.py" in names
    assert not any("__pycache__" in n or n.endswith(".pyc") for n in names)
    assert {"properties.py", "operators.py", "ui.py", "study.py"} <= set(names)
    wheel_names = wheel.namelist()
    assert "blender_phong/lighting.py" in wheel_names
    assert not any(n.startswith("phong_study/") for n in wheel_names)
    metadata = wheel.read(next(n for n in wheel_names if n.endswith("METADATA"))).decode()
    assert "Requires-Dist" not in metadata  # Blender provides numpy and OpenImageIO
    # Two builds of the same sources are byte-identical.
    assert _build(tmp_path / "again").read_bytes() == target.read_bytes()


@pytest.mark.blender
def test_installs_enables_and_disables_in_blender(tmp_path):
    target = _build(tmp_path / "dist")
    user = tmp_path / "user"
    old = os.environ.get("BLENDER_USER_RESOURCES")
    os.environ["BLENDER_USER_RESOURCES"] = str(user)
    try:
        result, _ = run(r'''
            import addon_utils, glob, sys
            phong_study.unregister()  # the prelude's copy; the installed one takes over
            res = bpy.ops.extensions.package_install_files(
                filepath=sys.argv[1], repo="user_default", enable_on_install=True)
            module = "bl_ext.user_default.phong_study"
            enabled = module in sys.modules and hasattr(bpy.types, "PHONG_OT_apply_study")
            props = hasattr(bpy.types.Material, "phong_study")
            site = glob.glob(os.path.join(bpy.utils.user_resource("EXTENSIONS"), ".local",
                                          "lib", "python*", "site-packages", "blender_phong",
                                          "lighting.py"))
            addon_utils.disable(module)
            emit({"res": sorted(res), "enabled": enabled, "props": props, "wheel": site,
                  "gone": not hasattr(bpy.types, "PHONG_OT_apply_study")
                          and not hasattr(bpy.types.Material, "phong_study")})
        ''', tmp_path, args=[str(target)])
    finally:
        if old is None:
            os.environ.pop("BLENDER_USER_RESOURCES")
        else:
            os.environ["BLENDER_USER_RESOURCES"] = old
    assert result["res"] == ["FINISHED"]
    assert result["enabled"] and result["props"]
    assert len(result["wheel"]) == 1  # Blender unpacked the bundled blender_phong wheel
    assert result["gone"]
