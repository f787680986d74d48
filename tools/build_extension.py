"""Build the installable Blender extension: ``dist/phong_study-<version>.zip``.

    python -m tools.build_extension [--output-dir dist] [--no-validate]

What goes in:
- the add-on folder ``addon/`` at the zip's root (``blender_manifest.toml`` next to
  ``__init__.py``), without caches;
- ``wheels/blender_phong-<version>-py3-none-any.whl``, the pure evaluator, built here.

Why build the wheel by hand rather than with pip: the project's pyproject also packages the
add-on as ``phong_study`` (for the bpy wheel), which must not travel twice. And the wheel carries
no ``Requires-Dist``: Blender unpacks extension wheels without resolving dependencies, and the
two ``blender_phong`` needs (numpy, OpenImageIO) ship with Blender itself.

After writing, the zip is checked with Blender's own validator (``blender_ext.py validate`` from
the bpy wheel's bundled add-on ``bl_pkg``) when it can be found. Exit 0 on success, 2 with one
line on stderr on bad input.
"""

from __future__ import annotations

import argparse
import base64
import glob
import hashlib
import importlib.util
import io
import os
import subprocess
import sys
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
    info.compress_type = zipfile.ZIP_DEFLATED
    info.external_attr = 0o644 << 16
    zf.writestr(info, data)


def core_version() -> str:
    """``blender_phong``'s version, from pyproject.toml."""
    with open(ROOT / "pyproject.toml", "rb") as fh:
        return tomllib.load(fh)["project"]["version"]


def wheel_name(version: str) -> str:
    return f"{CORE_NAME}-{version}-py3-none-any.whl"


def build_core_wheel(version: str) -> bytes:
    """The pure-Python wheel of ``blender_phong`` (PEP 427 layout, RECORD with hashes)."""
    dist_info = f"{CORE_NAME}-{version}.dist-info"
    entries: list[tuple[str, bytes]] = []
    for path in _files(CORE_DIR):
        entries.append((f"{CORE_NAME}/{path.relative_to(CORE_DIR).as_posix()}",
                        path.read_bytes()))
    metadata = (
        "Metadata-Version: 2.1\n"
        f"Name: {CORE_NAME}\n"
        f"Version: {version}\n"
        "Summary: Phong Study's standalone evaluator of the Phong lighting model\n"
        "License: GPL-3.0-or-later\n"
        "Requires-Python: >=3.11\n"
    ).encode()
    wheel = (
        b"Wheel-Version: 1.0\n"
        b"Generator: phong_study tools/build_extension.py\n"
        b"Root-Is-Purelib: true\n"
        b"Tag: py3-none-any\n"
    )
    entries.append((f"{dist_info}/METADATA", metadata))
    entries.append((f"{dist_info}/WHEEL", wheel))
    record = io.StringIO()
    for arcname, data in entries:
        digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
        record.write(f"{arcname},sha256={digest},{len(data)}\n")
    record.write(f"{dist_info}/RECORD,,\n")
    entries.append((f"{dist_info}/RECORD", record.getvalue().encode()))
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for arcname, data in entries:
            _write(zf, arcname, data)
    return buf.getvalue()


def read_manifest() -> dict:
    path = ADDON_DIR / "blender_manifest.toml"
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise BuildError(f"cannot read {path}: {exc}") from exc


def build_extension(output_dir: Path) -> Path:
    """Write the extension zip into ``output_dir`` and return its path."""
    manifest = read_manifest()
    version = core_version()
    wheel_arc = f"wheels/{wheel_name(version)}"
    listed = [w.removeprefix("./") for w in manifest.get("wheels", [])]
    if listed != [wheel_arc]:
        raise BuildError(f"blender_manifest.toml lists wheels {listed}, but the build makes "
                         f"['{wheel_arc}']: set wheels = [\"./{wheel_arc}\"]")
    wheel = build_core_wheel(version)
    output_dir.mkdir(parents=True, exist_ok=True)
    target = output_dir / f"{manifest['id']}-{manifest['version']}.zip"
    with zipfile.ZipFile(target, "w") as zf:
        for path in _files(ADDON_DIR):
            rel = path.relative_to(ADDON_DIR).as_posix()
            if rel.startswith("wheels/"):
                continue  # only the wheel built just now travels
            _write(zf, rel, path.read_bytes())
        _write(zf, wheel_arc, wheel)
    return target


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
    args = parser.parse_args(argv)
    try:
        target = build_extension(args.output_dir)
        if not args.no_validate:
            validate(target)
    except BuildError as exc:
        print(f"build_extension: {exc}", file=sys.stderr)
        return 2
    print(target)
    return 0


if __name__ == "__main__":
    sys.exit(main())
