"""Build the installable Blender extension: ``dist/phong_study-<version>.zip`` and, per platform,
``dist/phong_study-<version>-<platform>.zip`` with the evaluator's compiled kernels.

    python -m tools.build_extension [--output-dir dist] [--no-validate]
        [--platform linux-x64 ... | --platform all] [--python 3.14 ...]

What goes in:
- the add-on folder ``addon/`` at the zip's root (``blender_manifest.toml`` next to
  ``__init__.py``), without caches;
- ``wheels/blender_phong-<version>-py3-none-any.whl``, the pure evaluator, built here by
  setuptools' PEP 517 backend from the core's folder alone;
- with ``--platform``: one zip per platform (as ``blender --command extension build
  --split-platforms`` makes them: ``platforms = [that one]`` in its manifest), which also carries
  numba's and llvmlite's wheels for that platform and each Python in ``PYTHONS`` (the Pythons
  Blender runs: 3.11 in 4.5 and 5.0, 3.13 in 5.1 and later, 3.14 in distributions' builds).
  Blender's installer unpacks only the wheels of the running Python and platform, and Verify's
  evaluator child then finds numba beside ``blender_phong`` (``addon/verify.py``). The wheels
  come from PyPI through ``pip download`` into a cache outside the repository
  (``$PHONG_STUDY_WHEEL_CACHE``, default ``~/.cache/phong-study/extension-wheels``), downloaded
  once per machine; a build that cannot reach PyPI stops with one line saying so.

Why the wheel has a pyproject of its own (``CORE_PYPROJECT``) rather than the repository's: that
one also packages the add-on as ``phong_study`` (for the bpy wheel), the command line and the
bench, none of which may travel in the wheel. And the wheel carries no ``Requires-Dist``: Blender
unpacks extension wheels without resolving dependencies, and the two ``blender_phong`` needs
(numpy, OpenImageIO) ship with Blender itself.

After writing, the zip is checked with Blender's own validator (``blender_ext.py validate`` from
the bpy wheel's bundled add-on ``bl_pkg``) when it can be found. Exit 0 on success, 2 with one
line on stderr on bad input.
"""

from __future__ import annotations

import argparse
import ast
import glob
import importlib.util
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import tomllib
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ADDON_DIR = ROOT / "addon"
CORE_DIR = ROOT / "blender_phong"
CORE_NAME = "blender_phong"

#: Fixed timestamp so two builds of the same sources are byte-identical (zip's epoch is 1980).
_DATE_TIME = (1980, 1, 1, 0, 0, 0)
_SKIP_DIRS = {"__pycache__", ".pytest_cache", ".ruff_cache"}
_SKIP_SUFFIXES = {".pyc", ".pyo"}

#: The compiled kernels' packages, pinned to the versions tests/test_accel.py checks.
ACCEL_PACKAGES = ("numba==0.68.1", "llvmlite==0.50.0")
#: The Pythons of the Blenders the extension supports (blender_version_min 4.5).
PYTHONS = ("3.11", "3.13", "3.14")
#: Blender's platform names (the manifest's ``platforms``): the pip platform tag whose wheels
#: run there, and the Pythons of PYTHONS that PyPI has numba and llvmlite wheels for (none for
#: Windows on Arm's 3.11, none at all for Intel Macs: those Blenders run the portable zip's
#: numpy path, as every platform not listed here does).
PLATFORMS = {
    "linux-x64": ("manylinux_2_28_x86_64", PYTHONS),
    "linux-arm64": ("manylinux_2_28_aarch64", PYTHONS),
    "windows-x64": ("win_amd64", PYTHONS),
    "windows-arm64": ("win_arm64", ("3.13", "3.14")),
    "macos-arm64": ("macosx_14_0_arm64", PYTHONS),
}


class BuildError(Exception):
    """Something in the sources prevents a valid build; the message says what to fix."""


def _files(folder: Path) -> list[Path]:
    """Every file under ``folder`` that belongs in a package, sorted."""
    out = []
    for dirpath, dirnames, filenames in os.walk(folder):
        dirnames[:] = sorted(d for d in dirnames if d not in _SKIP_DIRS and not d.startswith("."))
        for name in sorted(filenames):
            if Path(name).suffix in _SKIP_SUFFIXES or name.startswith("."):
                continue
            out.append(Path(dirpath) / name)
    return out


def _write(zf: zipfile.ZipFile, arcname: str, data: bytes) -> None:
    info = zipfile.ZipInfo(arcname, date_time=_DATE_TIME)
    # Wheels are zips already: deflating them again gains nothing and costs seconds.
    info.compress_type = zipfile.ZIP_STORED if arcname.endswith(".whl") else zipfile.ZIP_DEFLATED
    info.external_attr = 0o644 << 16
    zf.writestr(info, data)


def core_version() -> str:
    """The project's version, from its one home: ``__version__`` in ``blender_phong/__init__.py``
    (read from the source, as setuptools' ``attr`` reads it for pyproject.toml)."""
    tree = ast.parse((CORE_DIR / "__init__.py").read_text(encoding="utf-8"))
    for node in tree.body:
        if isinstance(node, ast.Assign) and [getattr(t, "id", None) for t in node.targets] \
                == ["__version__"] and isinstance(node.value, ast.Constant):
            return str(node.value.value)
    raise BuildError(f"{CORE_DIR / '__init__.py'} has no __version__ = \"...\" line")


def wheel_name(version: str) -> str:
    return f"{CORE_NAME}-{version}-py3-none-any.whl"


#: The core's own pyproject, for the wheel the extension carries: the core alone (the
#: repository's pyproject also packages the add-on, the command line and the bench), and no
#: dependencies: Blender unpacks extension wheels without resolving them, and the two the core
#: needs (numpy, OpenImageIO) ship with Blender itself.
CORE_PYPROJECT = """\
[build-system]
requires = ["setuptools>=77"]
build-backend = "setuptools.build_meta"

[project]
name = "{name}"
version = "{version}"
description = "Phong Study's standalone evaluator of the Phong lighting model"
requires-python = ">=3.11"
license = "GPL-3.0-or-later"

[tool.setuptools]
packages = ["{name}"]
include-package-data = false

[tool.setuptools.package-data]
{name} = {data}
"""

#: Builds a wheel with the PEP 517 backend named above, in this Python (no isolated build
#: environment, so the build needs no network): ``python -c BUILD OUT_DIR``.
_BUILD = ("import sys\n"
          "from setuptools import build_meta\n"
          "print(build_meta.build_wheel(sys.argv[1]))\n")

#: Every file's date in the wheel (1980-01-01, zip's epoch): two builds are byte-identical.
_SOURCE_DATE_EPOCH = "315532800"


def build_core_wheel(version: str) -> bytes:
    """The pure-Python wheel of ``blender_phong``, built by setuptools' PEP 517 backend from a
    copy of the core's folder and :data:`CORE_PYPROJECT` (every file of the folder but
    caches, the same files whoever builds; dates fixed by ``SOURCE_DATE_EPOCH``)."""
    files = _files(CORE_DIR)
    data = sorted({p.relative_to(CORE_DIR).parent.as_posix() + "/*" for p in files
                   if p.suffix != ".py" and p.parent != CORE_DIR} |
                  {p.name for p in files if p.suffix != ".py" and p.parent == CORE_DIR})
    with tempfile.TemporaryDirectory(prefix="phong-study-wheel-") as tmp:
        source, out = Path(tmp) / "source", Path(tmp) / "out"
        for path in files:
            target = source / CORE_NAME / path.relative_to(CORE_DIR)
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(path.read_bytes())
        (source / "pyproject.toml").write_text(CORE_PYPROJECT.format(
            name=CORE_NAME, version=version, data=json.dumps(data)))
        out.mkdir()
        env = {**os.environ, "SOURCE_DATE_EPOCH": _SOURCE_DATE_EPOCH}
        proc = subprocess.run([sys.executable, "-c", _BUILD, str(out)], cwd=source, env=env,
                              capture_output=True, text=True)
        if proc.returncode != 0:
            lines = [s for s in (proc.stderr + proc.stdout).strip().splitlines() if s.strip()]
            raise BuildError(f"setuptools could not build the {CORE_NAME} wheel "
                             f"({lines[-1] if lines else 'no output'}): it needs setuptools>=77 "
                             f"in {sys.executable} (`pip install -e .[test]`)")
        built = out / proc.stdout.strip().splitlines()[-1]
        if built.name != wheel_name(version):
            raise BuildError(f"setuptools built {built.name}, expected {wheel_name(version)}")
        return built.read_bytes()


#: The lines of the source manifest the build writes its generated fields at.
_VERSION_MARK = re.compile(r"(?m)^# version: written here by tools/build_extension\.py.*\n")
_WHEELS_MARK = re.compile(r"(?m)^# wheels: written here by tools/build_extension\.py.*\n(?:#.*\n)*")


def read_manifest() -> dict:
    """The source manifest, which leaves ``version``, ``wheels`` and ``platforms`` to the
    build (:func:`manifest_text`)."""
    path = ADDON_DIR / "blender_manifest.toml"
    try:
        with open(path, "rb") as fh:
            manifest = tomllib.load(fh)
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise BuildError(f"cannot read {path}: {exc}") from exc
    for key in ("version", "wheels", "platforms"):
        if key in manifest:
            raise BuildError(f"{path} sets {key}: the build writes it (the version from "
                             f"blender_phong/__init__.py, the wheels it packs, each --platform "
                             f"zip's platform): remove it")
    return manifest


def wheel_cache() -> Path:
    """Where downloaded wheels are kept between builds (outside the repository)."""
    override = os.environ.get("PHONG_STUDY_WHEEL_CACHE")
    return Path(override) if override else Path.home() / ".cache" / "phong-study" / \
        "extension-wheels"


def accel_wheels(platform: str, python: str) -> list[Path]:
    """numba's and llvmlite's wheels (``ACCEL_PACKAGES``) for Blender platform ``platform`` and
    Python ``python`` ("3.14"): from the cache, else downloaded from PyPI into it."""
    folder = wheel_cache() / platform / python
    names = [spec.split("==")[0] for spec in ACCEL_PACKAGES]

    def cached() -> list[Path] | None:
        found = [sorted(folder.glob(f"{spec.replace('==', '-')}-*.whl")) for spec in
                 ACCEL_PACKAGES]
        return [hits[0] for hits in found] if all(len(hits) == 1 for hits in found) else None

    wheels = cached()
    if wheels is None:
        partial = folder.with_name(folder.name + ".partial")
        shutil.rmtree(partial, ignore_errors=True)
        partial.mkdir(parents=True)
        proc = subprocess.run(
            [sys.executable, "-m", "pip", "download", "--quiet", "--no-deps",
             "--disable-pip-version-check", "--only-binary=:all:", "--implementation", "cp",
             "--platform", PLATFORMS[platform][0], "--python-version", python, "--dest",
             str(partial), *ACCEL_PACKAGES], capture_output=True, text=True)
        if proc.returncode != 0:
            shutil.rmtree(partial, ignore_errors=True)
            lines = [s for s in (proc.stderr + proc.stdout).strip().splitlines() if s.strip()]
            raise BuildError(f"cannot download {' and '.join(ACCEL_PACKAGES)} for {platform}, "
                             f"Python {python} from PyPI ({lines[-1] if lines else 'pip failed'})"
                             ": check the network, or build the portable zip only "
                             "(no --platform)")
        shutil.rmtree(folder, ignore_errors=True)
        partial.rename(folder)  # complete, so a cut download is never taken for a cached one
        wheels = cached()
        if wheels is None:
            raise BuildError(f"pip downloaded {sorted(p.name for p in folder.iterdir())} into "
                             f"{folder}, not one wheel each of {', '.join(names)}")
    return wheels


def manifest_text(text: str, version: str, wheels: list[str], platform: str | None = None) -> str:
    """``blender_manifest.toml``'s text for a zip: the source's ``text`` with ``version``, the
    ``wheels`` it carries (paths inside the zip) and, for one platform's zip,
    ``platforms = [platform]`` written at the source's marked lines."""
    listed = "".join(f'  "./{w}",\n' for w in wheels)
    block = f"wheels = [\n{listed}]\n"
    if platform is not None:
        block += f'\nplatforms = ["{platform}"]\n'
    out, n = _VERSION_MARK.subn(lambda _: f'version = "{version}"\n', text)
    out, m = _WHEELS_MARK.subn(lambda found: found[0] + block, out)
    if (n, m) != (1, 1):
        raise BuildError("blender_manifest.toml has lost the '# version: written here by "
                         "tools/build_extension.py' or '# wheels: ...' line: the build writes "
                         "those fields there")
    return out


def _write_zip(target: Path, manifest: str, wheels: list[tuple[str, bytes]]) -> None:
    with zipfile.ZipFile(target, "w") as zf:
        for path in _files(ADDON_DIR):
            rel = path.relative_to(ADDON_DIR).as_posix()
            if rel.startswith("wheels/"):
                continue  # only the wheels of this build travel
            data = path.read_bytes()
            if rel == "blender_manifest.toml":
                data = manifest.encode()
            _write(zf, rel, data)
        for arcname, data in wheels:
            _write(zf, arcname, data)


def build_extension(output_dir: Path, platforms: list[str] | tuple[str, ...] = (),
                    pythons: list[str] | tuple[str, ...] = PYTHONS) -> Path:
    """Write the portable extension zip into ``output_dir`` and, for each of ``platforms``
    (Blender's names, keys of ``PLATFORMS``), the zip with the compiled kernels for
    ``pythons``. Returns the last zip written (the portable one when ``platforms`` is empty)."""
    return build_extensions(output_dir, platforms, pythons)[-1]


def build_extensions(output_dir: Path, platforms: list[str] | tuple[str, ...] = (),
                     pythons: list[str] | tuple[str, ...] = PYTHONS) -> list[Path]:
    """:func:`build_extension`, returning every zip written: the portable one first."""
    manifest = read_manifest()
    version = core_version()
    wheel_arc = f"wheels/{wheel_name(version)}"
    for name in platforms:
        if name not in PLATFORMS:
            raise BuildError(f"unknown platform {name!r}: one of {', '.join(PLATFORMS)}")
    for python in pythons:
        if python not in PYTHONS:
            raise BuildError(f"unsupported Python {python!r}: one of {', '.join(PYTHONS)}")
    wheel = build_core_wheel(version)
    output_dir.mkdir(parents=True, exist_ok=True)
    base = f"{manifest['id']}-{version}"
    targets = [output_dir / f"{base}.zip"]
    text = (ADDON_DIR / "blender_manifest.toml").read_text()
    _write_zip(targets[0], manifest_text(text, version, [wheel_arc]), [(wheel_arc, wheel)])
    for name in platforms:
        extra = [path for python in pythons if python in PLATFORMS[name][1]
                 for path in accel_wheels(name, python)]
        arcs = [wheel_arc] + [f"wheels/{p.name}" for p in extra]
        target = output_dir / f"{base}-{name.replace('-', '_')}.zip"
        _write_zip(target, manifest_text(text, version, arcs, name),
                   [(wheel_arc, wheel)] + [(f"wheels/{p.name}", p.read_bytes()) for p in extra])
        targets.append(target)
    return targets


def blender_ext_script() -> Path | None:
    """Blender's extension command-line tool, from the bpy wheel or $BLENDER_EXT_PY."""
    override = os.environ.get("BLENDER_EXT_PY")
    if override:
        return Path(override)
    spec = importlib.util.find_spec("bpy")  # finds the package without importing it
    if spec is None or not spec.submodule_search_locations:
        return None
    root = list(spec.submodule_search_locations)[0]
    hits = sorted(glob.glob(os.path.join(root, "*", "scripts", "addons_core", "bl_pkg", "cli",
                                         "blender_ext.py")))
    return Path(hits[-1]) if hits else None


def validate(zip_path: Path) -> str:
    """Run Blender's own validator on the zip. Returns its output; raises BuildError if invalid."""
    script = blender_ext_script()
    if script is None:
        raise BuildError("Blender's blender_ext.py validator was not found: install the bpy "
                         "wheel or set BLENDER_EXT_PY, or pass --no-validate")
    proc = subprocess.run([sys.executable, str(script), "validate", str(zip_path)],
                          capture_output=True, text=True)
    text = (proc.stdout + proc.stderr).strip()
    if proc.returncode != 0:
        raise BuildError(f"Blender's validator rejected {zip_path.name}: {text}")
    return text


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tools.build_extension",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--output-dir", type=Path, default=ROOT / "dist")
    parser.add_argument("--no-validate", action="store_true",
                        help="skip Blender's manifest and package validator")
    parser.add_argument("--platform", action="append", default=[],
                        choices=[*PLATFORMS, "all"],
                        help="also build this platform's zip with the compiled kernels "
                             "(repeatable; 'all' for every platform)")
    parser.add_argument("--python", action="append", choices=PYTHONS,
                        help="the platform zips carry kernels for this Python (repeatable; "
                             f"default: {', '.join(PYTHONS)})")
    args = parser.parse_args(argv)
    platforms = list(PLATFORMS) if "all" in args.platform else list(dict.fromkeys(args.platform))
    try:
        targets = build_extensions(args.output_dir, platforms, tuple(args.python or PYTHONS))
        if not args.no_validate:
            for target in targets:
                validate(target)
    except BuildError as exc:
        print(f"build_extension: {exc}", file=sys.stderr)
        return 2
    for target in targets:
        print(target)
    return 0


if __name__ == "__main__":
    sys.exit(main())
