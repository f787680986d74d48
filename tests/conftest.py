"""Suite-wide options: whether Blender tests run, and a one-line summary of what did run.

``--blender=auto`` (default) skips ``@pytest.mark.blender`` tests when this Python has no bpy,
``require`` makes a missing bpy a usage error (``make test`` and CI use it, so a broken venv can
never pass by skipping), ``off`` skips them always. ``--summary-json PATH`` writes the counts for
``.ci/summary.py`` to add up over both venvs, with the peak memory of this pytest process and
of its children. Every property test (``@given``) runs under a memory limit of its own
(``tests/memory_limit.py``), so a runaway allocation fails that test instead of the run.
"""

from __future__ import annotations

import importlib.metadata
import json
import os
import platform
import re
import resource
from pathlib import Path

import pytest
from memory_limit import limited, peak_resident

from phong_cli.blender_runner import BlenderNotFound, bpy_python

#: pytester: tests/test_memory_limit.py runs a whole session of this conftest.
pytest_plugins = ("pytester",)

#: What `_bpy_description` found, computed once per session.
BPY = pytest.StashKey["str | None"]()


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("phong-study")
    group.addoption("--blender", choices=("auto", "require", "off"), default="auto",
                    help="run tests marked `blender`: auto = if bpy is installed (default), "
                         "require = fail when it is not, off = skip them")
    group.addoption("--real-blender", choices=("auto", "require", "off"), default="auto",
                    help="the real-Blender tier (tests/real_blender: a Blender program, its "
                         "extension installer and GUI): auto = run it when the chroot is built "
                         "or $PHONG_REAL_BLENDER is set (default), require = fail when neither "
                         "is, off = do not collect it")
    group.addoption("--summary-json", metavar="PATH", default=None,
                    help="write this run's counts (passed, failed, ...) as JSON to PATH")


def _bpy_description() -> str | None:
    """Which bpy the Blender tests would run, without importing it; None when there is none."""
    try:
        python = bpy_python()
    except BlenderNotFound:
        return None
    if os.environ.get("PHONG_STUDY_BPY_PYTHON"):
        return f"bpy in {python}"
    return f"bpy {importlib.metadata.version('bpy')}"


def pytest_configure(config: pytest.Config) -> None:
    config.stash[BPY] = _bpy_description()
    if config.getoption("--blender") == "require" and config.stash[BPY] is None:
        raise pytest.UsageError(
            "--blender=require but this Python has no bpy: run `make test` (it builds .venv311 "
            "and .venv313), or `pip install -e .[blender]` on Python 3.11 / 3.13")


def pytest_ignore_collect(collection_path: Path, config: pytest.Config) -> bool | None:
    # The wheel runs of `make test` leave the real-Blender tier to its own run.
    if config.getoption("--real-blender") == "off" and collection_path.name == "real_blender":
        return True
    return None


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    mode = config.getoption("--blender")
    if mode == "off":
        reason = "Blender tests switched off (--blender=off)"
    elif config.stash[BPY] is None:
        reason = "no bpy in this Python: `pip install -e .[blender]` or run `make test`"
    else:
        return
    skip = pytest.mark.skip(reason=reason)
    for item in items:
        if "blender" in item.keywords:
            item.add_marker(skip)


#: The backends every closed-form and hard-case test runs on (``backend`` fixture), as mitsuba3
#: runs each test on every variant.
BACKENDS = ("numpy", "numba")


@pytest.fixture(scope="session", params=BACKENDS)
def backend(request):
    """The backend under test (``blender_phong.backend``), each one explicitly: a test that
    takes this runs once on numpy and once on numba. numba is skipped only when it is not
    installed; installed but not loading is a failure, not a silent numpy run."""
    from blender_phong import backend as backends

    if request.param == "numba":
        pytest.importorskip("numba", reason="numba (the `fast` extra) is not installed")
    chosen = backends.choose(request.param)
    assert chosen.name == request.param, chosen.description
    return chosen


@pytest.fixture(scope="session")
def shade(backend):
    """``lighting.shade`` on the backend under test. On numpy it is ``lighting.shade`` itself
    (the definition); on numba the compiled formula on the same inputs, n and e normalised
    first as ``lighting.shade`` does when they are not promised unit (the compiled formula
    takes one set of coefficients, one exponent and model, and no flips)."""
    from blender_phong import lighting

    if backend.name == "numpy":
        return lighting.shade

    def compiled(points, normals, eye, k_a, k_d, k_s, exponent, blinn, lights, flip=None,
                 unit=False, slips=None):
        assert flip is None and slips is None, "the compiled formula has no flips or slips"
        if not unit:
            normals, eye = lighting.normalize(normals), lighting.normalize(eye)
        return backend.shade(points, normals, eye, k_a, k_d, k_s, exponent, blinn, lights)

    return compiled


#: (property tests, examples run): summed from the statistics hypothesis's pytest plugin
#: leaves on every item (its "N passing, M failing, and K invalid test cases" per phase).
_HYPOTHESIS = {"tests": 0, "examples": 0}
_CASES = re.compile(r"(\d+) passing, (\d+) failing, and (\d+) invalid test cases")


#: The test during which this process's peak memory was last raised, and that peak (kB).
_PEAK = {"test": None, "kb": 0}


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_call(item):
    # a property test draws inputs no one chose: it may not grow the process without bound
    if getattr(getattr(item, "obj", None), "is_hypothesis_test", False):
        with limited():
            yield
    else:
        yield
    kb = peak_resident() // 1024
    if kb > _PEAK["kb"]:
        _PEAK.update(test=item.nodeid, kb=kb)


def peak_memory() -> dict:
    """Peak resident memory (MB) of this process (``memory_limit.peak_resident``: its own,
    not its parent's), the test during which it was reached, and the peak of its waited-for
    children so far (``ru_maxrss``: the largest single child, not a sum; a forked child's
    count starts from its parent's size at the fork)."""
    mb = 1024.0  # ru_maxrss is in kB on Linux
    return {"peak_rss_mb": round(peak_resident() / 2**20),
            "peak_rss_test": _PEAK["test"],
            "peak_rss_children_mb":
                round(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / mb)}


def _reached_in(test: str | None) -> str:
    return f" (reached in {test})" if test else ""


def pytest_runtest_teardown(item):
    text = getattr(item, "hypothesis_statistics", None)
    if text:
        _HYPOTHESIS["tests"] += 1
        _HYPOTHESIS["examples"] += sum(int(a) + int(b) for a, b, _ in _CASES.findall(text))


def pytest_terminal_summary(terminalreporter, exitstatus: int, config: pytest.Config) -> None:
    stats = terminalreporter.stats

    def count(key: str) -> int:
        # Only test reports: collection errors are CollectReports without a `when`.
        return sum(1 for r in stats.get(key, []) if getattr(r, "when", None) is not None)

    def ran(marker: str) -> int:
        return sum(1 for key in ("passed", "failed") for r in stats.get(key, [])
                   if getattr(r, "when", None) == "call" and marker in r.keywords)

    blender_ran = ran("blender")
    counts = {
        "passed": count("passed"),
        "failed": count("failed"),
        "skipped": count("skipped"),
        "errors": len(stats.get("error", [])),
        "xfailed": count("xfailed"),
        "xpassed": count("xpassed"),
        "blender_ran": blender_ran,
        "real_blender_ran": ran("real_blender"),
        "hypothesis_tests": _HYPOTHESIS["tests"],
        "hypothesis_examples": _HYPOTHESIS["examples"],
        **peak_memory(),
    }
    bpy = config.stash[BPY] or "no bpy"
    head = f"Python {platform.python_version()}, {bpy}"
    real = getattr(config, "phong_real_blender", None)  # set by tests/real_blender/conftest.py
    if real:
        head += f", {real}"
    terminalreporter.write_line(
        f"phong-study: {head}: {counts['passed']} passed, {counts['failed']} failed, "
        f"{counts['skipped']} skipped, {counts['errors']} errors "
        f"({blender_ran} Blender tests ran, {counts['real_blender_ran']} real-Blender tests ran, "
        f"exit status {int(exitstatus)}); peak memory {counts['peak_rss_mb']} MB"
        f"{_reached_in(counts['peak_rss_test'])}, largest child "
        f"{counts['peak_rss_children_mb']} MB")
    if _HYPOTHESIS["tests"]:
        terminalreporter.write_line(
            f"phong-study: hypothesis ran {_HYPOTHESIS['examples']} examples over "
            f"{_HYPOTHESIS['tests']} property tests")

    path = config.getoption("--summary-json")
    if path:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(json.dumps({"environment": head, "exitstatus": int(exitstatus),
                                          **counts}, indent=1) + "\n")
