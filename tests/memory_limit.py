"""A memory limit of their own for the property tests
(docs/bad-input.md#property-based-tests-hypothesis).

Hypothesis draws inputs no one chose; one that slipped past the bounds in ``limits.py`` could
make the pytest process allocate without end, and the kernel's OOM killer would then end the
whole run (it did: 24 GB in tests/test_bad_input_fuzz.py). Under :func:`limited`, the process
may grow by at most :data:`PROPERTY_TEST_MEMORY` bytes of address space (``RLIMIT_AS``, soft
limit, raised back afterwards), so such an allocation raises MemoryError inside the test: that
test fails with its example (or the command line refuses it in one line, which the fuzz tests
count as a failure too), and the run goes on. Subprocesses a test starts inherit the limit.

``tests/conftest.py`` puts every ``@given`` test under it.
"""

from __future__ import annotations

import contextlib
import resource

#: How far a property test's process may grow (address space). The inputs the property tests
#: draw are refused above ``limits.MEMORY_CAP`` (2 GiB in the fuzz tests, counted as a whole
#: image) and typically need well under 0.5 GB; 3 GiB leaves room for numba's and
#: OpenImageIO's own reservations and still stops a runaway long before a machine's memory.
PROPERTY_TEST_MEMORY = 3 * 2**30


def _status(key):
    """A size of /proc/self/status (bytes), or None where /proc has no status."""
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith(key + ":"):
                    return int(line.split()[1]) * 1024
    except OSError:
        return None
    return None


def address_space():
    """This process's address space now (VmSize, bytes), or None where /proc has no status."""
    return _status("VmSize")


def peak_resident():
    """This process's own peak resident memory (bytes): Linux's VmHWM, which starts afresh
    when a program is executed, where ``ru_maxrss`` keeps the peak of the process it was
    forked from (a pytest started by a 3 GB pytest reports 3 GB before allocating a byte).
    ``ru_maxrss`` where /proc has no status."""
    peak = _status("VmHWM")
    if peak is None:
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # kB on Linux
    return peak


@contextlib.contextmanager
def limited(extra=PROPERTY_TEST_MEMORY):
    """Within the block, the process may grow by ``extra`` bytes of address space at most."""
    now = address_space()
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    if now is None:
        yield None
        return
    limit = now + extra
    if hard != resource.RLIM_INFINITY:
        limit = min(limit, hard)
    if soft != resource.RLIM_INFINITY:
        limit = min(limit, soft)
    resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
    try:
        yield limit
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))
