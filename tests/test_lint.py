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


def test_complexity_rule_fires_above_the_bar(tmp_path):
    # C901 with the project's max-complexity: a function with one branch more than the bar is
    # reported, one at the bar is not.
    import tomllib

    bar = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["ruff"]["lint"][
        "mccabe"]["max-complexity"]
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")

    def function(name, branches):  # complexity 1 + branches
        body = "".join(f"    if x == {i}:\n        return {i}\n" for i in range(branches))
        return f"def {name}(x):\n{body}    return -1\n"

    (tmp_path / "planted.py").write_text(function("at_bar", bar - 1) + "\n\n" +
                                         function("over_bar", bar))
    proc = ruff(["check", "--no-cache", "--select", "C901", "--output-format", "json", "."],
                tmp_path)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert [f["message"].split("`")[1] for f in json.loads(proc.stdout)] == ["over_bar"]


def mypy(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    if importlib.util.find_spec("mypy") is None:
        pytest.skip("mypy is not installed: `pip install -e .[test]`")
    return subprocess.run([sys.executable, "-m", "mypy", "--no-incremental", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=600)


def test_the_core_type_checks_and_a_planted_error_is_found(tmp_path):
    # `make lint` runs mypy with pyproject's [tool.mypy] (files = the core); a copy of the core
    # with one wrong hint fails it, so the check can fail.
    proc = mypy([], ROOT)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    shutil.copytree(ROOT / "blender_phong", tmp_path / "blender_phong",
                    ignore=shutil.ignore_patterns("__pycache__"))
    (tmp_path / "blender_phong" / "planted.py").write_text(
        "from .tolerances import CYCLES_MAX_ABS\n\n\n"
        "def tolerance() -> str:\n    return CYCLES_MAX_ABS\n")
    proc = mypy([], tmp_path)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "planted.py:5: error: Incompatible return value type" in proc.stdout, proc.stdout
