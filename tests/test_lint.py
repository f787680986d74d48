"""ruff is clean on the repo, and its banned-API rule (TID251) really guards the pure core: a
planted ``import bpy`` under blender_phong/ is reported, the same line under addon/ is not."""

from __future__ import annotations

import importlib.util
import json
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def ruff_command() -> list[str]:
    if importlib.util.find_spec("ruff") is not None:
        return [sys.executable, "-m", "ruff"]
    exe = shutil.which("ruff")
    if exe is None:
        pytest.skip("ruff is not installed: `pip install -e .[test]`")
    return [exe]


def ruff(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(ruff_command() + args, cwd=cwd, capture_output=True, text=True,
                          timeout=120)


def test_repo_is_ruff_clean():
    # The venvs are git-ignored, but a copy without .git would still lint them: exclude by name.
    proc = ruff(["check", "--no-cache", "--output-format", "concise",
                 "--extend-exclude", ".venv*", "."], ROOT)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_banned_api_fires_in_the_pure_core_only(tmp_path):
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    shutil.copytree(ROOT / "blender_phong", tmp_path / "blender_phong",
                    ignore=shutil.ignore_patterns("__pycache__"))
    planted = textwrap.dedent("""\
        import bpy
        import bmesh


        def f():
            from mathutils import Vector

            return Vector
        """)
    (tmp_path / "blender_phong" / "planted.py").write_text(planted)
    (tmp_path / "addon").mkdir()
    (tmp_path / "addon" / "planted.py").write_text(planted)

    proc = ruff(["check", "--no-cache", "--select", "TID251", "--output-format", "json", "."],
                tmp_path)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    findings = sorted(
        (Path(f["filename"]).relative_to(tmp_path).as_posix(), f["location"]["row"], f["code"])
        for f in json.loads(proc.stdout)
    )
    # Exactly the three planted imports: the real modules have none, addon/ is exempt.
    assert findings == [
        ("blender_phong/planted.py", 1, "TID251"),
        ("blender_phong/planted.py", 2, "TID251"),
        ("blender_phong/planted.py", 6, "TID251"),
    ]
    messages = {f["message"] for f in json.loads(proc.stdout)}
    assert all("pure core" in m for m in messages), messages
