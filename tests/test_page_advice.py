"""numpy's huge-page advice is off in the CLI's process, and kept when the user chose.

numpy's switch returns the setting it replaces, so a second call tells what the first left."""

import os
import subprocess
import sys

import pytest

from blender_phong import page_advice

PROBE = """
import importlib, sys
from blender_phong import cli
cli.main(sys.argv[1:])
for name in ("numpy._core.multiarray", "numpy.core.multiarray"):
    try:
        setter = importlib.import_module(name)._set_madvise_hugepage
        break
    except (ImportError, AttributeError):
        continue
print("advice", setter(True))
"""


def advice_after_cli(argv, **env):
    environ = {k: v for k, v in os.environ.items() if k != page_advice.ENV}
    environ.update(env)
    proc = subprocess.run([sys.executable, "-c", PROBE, *argv], capture_output=True,
                          text=True, env=environ, timeout=120)
    return proc.stdout.strip().splitlines()[-1]


@pytest.mark.parametrize("argv", [["verify", "/no/such/folder"], ["--version"]])
def test_the_cli_turns_the_advice_off(argv):
    # numpy's default on Linux is on (the last test): without the CLI's call this prints True
    assert advice_after_cli(argv) == "advice False"


def test_a_value_the_user_set_is_kept():
    assert advice_after_cli(["verify", "/no/such/folder"], NUMPY_MADVISE_HUGEPAGE="1") \
        == "advice True"


def test_numpy_default_is_on_here_so_the_test_can_fail():
    environ = {k: v for k, v in os.environ.items() if k != page_advice.ENV}
    out = subprocess.run([sys.executable, "-c", PROBE.replace("cli.main(sys.argv[1:])", ""),
                          ], capture_output=True, text=True, env=environ, timeout=120)
    assert out.stdout.strip().splitlines()[-1] == "advice True"


def test_child_env_keeps_the_users_choice(monkeypatch):
    monkeypatch.delenv(page_advice.ENV, raising=False)
    assert page_advice.child_env() == {page_advice.ENV: "0"}
    monkeypatch.setenv(page_advice.ENV, "1")
    assert page_advice.child_env() == {}
