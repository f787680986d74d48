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
    # the version has one home (blender_phong.__version__): the build writes it and the
    # wheel's name into the zip's manifest, and the package's metadata reads it too
    assert "version" not in m and "wheels" not in m
    import importlib.metadata

    import blender_phong

    version = blender_phong.__version__
    assert importlib.metadata.version("blender_phong") == version


def test_the_built_manifest_carries_the_one_version(tmp_path):
    import blender_phong
    from tools import build_extension

    version = blender_phong.__version__
    target = build_extension.build_extension(tmp_path)
    assert target.name == f"phong_study-{version}.zip"
    with zipfile.ZipFile(target) as zf:
        m = tomllib.loads(zf.read("blender_manifest.toml").decode())
        assert m["version"] == version
        assert m["wheels"] == [f"./wheels/blender_phong-{version}-py3-none-any.whl"]
        assert zf.namelist().count(m["wheels"][0].removeprefix("./")) == 1
    assert "platforms" not in m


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


def _blender_ext():
    """Blender's own extension tool (bl_pkg's blender_ext.py) as a module: its wheel-platform
    and wheel-Python rules, the ones ``blender --command extension build --split-platforms``
    applies, are an independent check on the pip tags the build downloads by."""
    import importlib.util

    from tools import build_extension

    path = build_extension.blender_ext_script()
    spec = importlib.util.spec_from_file_location("_phong_blender_ext", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def platform_zips(tmp_path_factory):
    """Every platform zip (wheels from the cache in ~/.cache/phong-study, downloaded from PyPI
    the first time on a machine), each checked by Blender's validator inside the build."""
    out = tmp_path_factory.mktemp("platform-zips")
    proc = subprocess.run([sys.executable, "-m", "tools.build_extension", "--output-dir",
                           str(out), "--platform", "all"], cwd=ROOT, capture_output=True,
                          text=True, timeout=3600)
    assert proc.returncode == 0, proc.stderr
    return [Path(p) for p in proc.stdout.split()]


@pytest.mark.blender
def test_each_platform_zip_carries_the_kernels_for_its_platform_and_pythons(platform_zips):
    from tools import build_extension as be

    ext = _blender_ext()
    portable, *zips = platform_zips
    assert portable.name == "phong_study-0.1.0.zip"
    assert [z.name for z in zips] == [f"phong_study-0.1.0-{p.replace('-', '_')}.zip"
                                      for p in be.PLATFORMS]
    for platform, zip_path in zip(be.PLATFORMS, zips):
        with zipfile.ZipFile(zip_path) as zf:
            manifest = tomllib.loads(zf.read("blender_manifest.toml").decode())
            wheels = sorted(n for n in zf.namelist() if n.endswith(".whl"))
        assert manifest["platforms"] == [platform]
        assert sorted(w.removeprefix("./") for w in manifest["wheels"]) == wheels
        pythons = be.PLATFORMS[platform][1]
        assert len(wheels) == 1 + 2 * len(pythons), (platform, wheels)
        found = set()
        for wheel in wheels:
            name = wheel.removeprefix("wheels/")
            if name.startswith("blender_phong-"):
                continue
            # Blender's own rules: this wheel is installed on this platform, and on no other
            assert ext.blender_platform_compatible_with_wheel_platform_from_filepath(
                platform, name), (platform, name)
            assert not any(ext.blender_platform_compatible_with_wheel_platform_from_filepath(
                other, name) for other in be.PLATFORMS if other != platform), name
            (version,) = ext.python_versions_from_wheel(name)
            found.add((name.split("-")[0], ".".join(map(str, version))))
        assert found == {(pkg, py) for pkg in ("numba", "llvmlite") for py in pythons}
    # The portable zip stays small and claims no platform: it runs the numpy path anywhere.
    with zipfile.ZipFile(portable) as zf:
        assert "platforms" not in tomllib.loads(zf.read("blender_manifest.toml").decode())
        assert [n for n in zf.namelist() if n.endswith(".whl")] == [
            "wheels/blender_phong-0.1.0-py3-none-any.whl"]


@pytest.mark.blender
def test_platform_zips_pass_blenders_validator(platform_zips):
    from tools import build_extension as be

    for zip_path in platform_zips:
        assert "Success" in be.validate(zip_path), zip_path


def test_a_build_without_pypi_stops_with_one_line(tmp_path):
    env = dict(os.environ, PHONG_STUDY_WHEEL_CACHE=str(tmp_path / "empty-cache"),
               PIP_INDEX_URL="http://127.0.0.1:9/simple", PIP_RETRIES="0", PIP_TIMEOUT="2",
               PIP_NO_CACHE_DIR="1", PIP_FIND_LINKS="")
    proc = subprocess.run([sys.executable, "-m", "tools.build_extension", "--output-dir",
                           str(tmp_path / "dist"), "--platform", "linux-x64", "--python",
                           "3.14", "--no-validate"], cwd=ROOT, capture_output=True, text=True,
                          env=env, timeout=600)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("build_extension: cannot download numba==0.68.1 and "
                               "llvmlite==0.50.0 for linux-x64, Python 3.14 from PyPI"), lines
    assert "check the network" in lines[0]
    assert list((tmp_path / "empty-cache" / "linux-x64").iterdir()) == []  # nothing half-kept
