"""The property tests' memory limit (tests/memory_limit.py, put on every @given test by
tests/conftest.py): a runaway allocation fails its own test, with its example, or is refused
by the command line in one line, instead of growing the process until the OOM killer ends
the run (docs/bad-input.md#property-based-tests-hypothesis)."""

from __future__ import annotations

import json
import resource
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from memory_limit import PROPERTY_TEST_MEMORY, address_space, limited
from study_scenes import study_scene

from phong_cli import cli

pytestmark = pytest.mark.skipif(address_space() is None,
                                reason="no /proc/self/status: the limit cannot be set")

HERE = Path(__file__).resolve().parent


@settings(max_examples=1, deadline=None)
@given(extra=st.just(2**30))
def test_an_allocation_past_the_limit_raises_inside_a_property_test(extra):
    # 4 GiB: this machine could give it (so without the limit this test fails), the limit
    # does not let the process grow that far
    with pytest.raises(MemoryError):
        np.ones(PROPERTY_TEST_MEMORY + extra, dtype=np.uint8)
    np.ones(2**20)  # and the process goes on


def test_the_limit_is_lifted_after_the_test():
    before = resource.getrlimit(resource.RLIMIT_AS)
    with limited(2**30) as limit:
        assert resource.getrlimit(resource.RLIMIT_AS)[0] == limit
        assert limit <= address_space() + 2**30
    assert resource.getrlimit(resource.RLIMIT_AS) == before


@settings(max_examples=1, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(side=st.just(20000))
def test_a_runaway_evaluation_is_one_line_under_the_limit(capfd, tmp_path, monkeypatch, side):
    # With the fixed cap lifted (as if the bound had a hole), an anti-aliased 20000² image
    # asks for ~200 GB: under the limit the command line ends in its one line, exit 2,
    # instead of the process growing until the kernel kills it.
    from blender_phong import limits

    monkeypatch.setattr(limits, "MEMORY_CAP", 2**60)
    scene = study_scene(side, side)
    scene.render.aa_samples = 4
    scene.save(tmp_path / "scene.json")
    capfd.readouterr()
    code = cli.main(["evaluate", str(tmp_path / "scene.json"), "-o", str(tmp_path / "r.exr")])
    err = capfd.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert err.startswith("blender-phong: error: Unable to allocate"), err
    assert not (tmp_path / "r.exr").exists()


def test_a_runaway_property_test_fails_alone_and_the_run_goes_on(pytester):
    # A whole pytest session with this suite's conftest: a property test whose example
    # allocates 6 GiB fails, with its failing example, and the next test still runs; the
    # summary JSON records the session's peak memory.
    pytester.makeconftest((HERE / "conftest.py").read_text())
    pytester.makepyfile(memory_limit=(HERE / "memory_limit.py").read_text())
    pytester.makepyfile(test_runaway="""
        import numpy as np
        from hypothesis import given, settings, strategies as st

        @settings(max_examples=3, deadline=None, database=None)
        @given(gib=st.sampled_from([6]))
        def test_runaway(gib):
            np.ones(gib * 2**30, dtype=np.uint8)

        def test_after():
            assert True
    """)
    summary = pytester.path / "summary.json"
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider", "--blender=off",
                                           f"--summary-json={summary}")
    result.assert_outcomes(passed=1, failed=1)
    result.stdout.fnmatch_lines(["*MemoryError: Unable to allocate 6.00 GiB*", "*gib=6*"])
    doc = json.loads(summary.read_text())
    assert doc["failed"] == 1 and doc["passed"] == 1
    assert 0 < doc["peak_rss_mb"] < 2048     # the 6 GiB were never allocated


def test_a_child_reports_its_own_peak_not_its_parents():
    # A process that has touched 1 GiB starts a Python: the child's ru_maxrss starts from its
    # parent's size at the fork, its own peak (what the summary reports) does not.
    parent = f"""
import subprocess, sys
import numpy as np
block = np.ones(2**30, dtype=np.uint8)   # touched: 1 GiB resident
child = "import resource, sys; sys.path.insert(0, {str(HERE)!r}); " \\
        "from memory_limit import peak_resident; " \\
        "print(peak_resident() // 2**20, " \\
        "resource.getrusage(resource.RUSAGE_SELF).ru_maxrss // 1024)"
print(subprocess.run([sys.executable, "-c", child], capture_output=True, text=True).stdout)
"""
    out = subprocess.run([sys.executable, "-c", parent], capture_output=True, text=True,
                         timeout=120)
    own, inherited = (int(x) for x in out.stdout.split())
    assert inherited >= 1024, out.stdout   # the measure this replaces would say 1 GiB
    assert own < 200, out.stdout
