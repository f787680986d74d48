"""The installed ``blender-phong`` console script, for tests that run it as a user would (in a
subprocess, where anything C libraries write to the file descriptors shows too). Imported by
name: tests/ is on sys.path."""

import shutil
import sys
from pathlib import Path

import pytest


def console_script():
    """Path of ``blender-phong`` beside this Python (the venv's), else on PATH; skips the test
    when it is not installed."""
    exe = Path(sys.executable).with_name("blender-phong")
    if not exe.exists():
        found = shutil.which("blender-phong")
        if found is None:
            pytest.skip("the blender-phong console script is not installed: pip install -e .")
        exe = Path(found)
    return str(exe)
