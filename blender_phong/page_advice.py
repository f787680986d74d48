"""numpy's huge-page advice, off for the evaluator's short-lived processes.

On Linux numpy asks the kernel for 2 MB pages (``madvise(MADV_HUGEPAGE)``) for every array of
4 MB or more. A process that evaluates once (``verify``, ``grade``, Verify's child: a fresh
process per click) touches all of its arrays, about 0.5 GB at 1920x1080, for the first time.
Where free memory is handed back to a hypervisor (free page reporting: cloud VMs, WSL2) each
2 MB page is one the host must supply again, and the first evaluation in a process spent
0.4-3.8 s (median 2.3 s) in the kernel instead of 0.2-0.4 s (measured on this project's
Firecracker VMs, docs/performance.md, "Inside Blender"). Ordinary 4 KB pages give the same
results; a long-lived process that reuses its pages loses nothing either way. A value the user
set in ``$NUMPY_MADVISE_HUGEPAGE`` is always kept.
"""

from __future__ import annotations

import importlib
import os

#: numpy's own variable for the advice, read once when numpy is imported.
ENV = "NUMPY_MADVISE_HUGEPAGE"
#: Its value for the processes this project starts.
OFF = "0"


def child_env() -> dict[str, str]:
    """The variable a child process gets (empty when the user chose a value)."""
    return {} if ENV in os.environ else {ENV: OFF}


def turn_off() -> bool:
    """Turn the advice off in this process, after numpy's import (numpy's own switch, which
    its import calls with ``$NUMPY_MADVISE_HUGEPAGE``). Returns whether it was turned off
    here: not when the user set the variable, nor where numpy has no such switch."""
    if ENV in os.environ:
        return False
    for name in ("numpy._core.multiarray", "numpy.core.multiarray"):
        try:
            setter = importlib.import_module(name)._set_madvise_hugepage
        except (ImportError, AttributeError):
            continue
        setter(False)
        return True
    return False
