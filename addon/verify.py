"""Run the evaluator's ``verify`` verb in a plain Python process and read its JSON result.

Why a subprocess: the evaluator reads EXRs through OpenImageIO, and bpy-as-a-module's bundled
OpenImageIO and PyPI's are ABI-incompatible in one process; a separate process is safe in every
kind of Blender. The child is Blender's own Python (``sys.executable``: the bundled one in
blender.org builds, the system's in Linux distributions' builds, the venv's with the bpy wheel),
with the folder holding ``blender_phong`` (the extension's wheel) on its path.
``$PHONG_STUDY_EVAL_PYTHON`` overrides the interpreter.

Contract with ``blender_phong.cli``: ``verify OUT_DIR --json --tol T [--reference-exr]``
prints one JSON object on stdout and exits 0 (within tolerance), 1 (outside) or 2 (bad input,
one line on stderr). The keys read here are ``passed``, ``max_abs``, ``share_within``,
``report_path`` and, when the evaluator gives them, ``summary`` (one line, "PASS: ..." /
"FAIL: ...") and ``rule``.
"""

import json
import os
import subprocess
import sys
from dataclasses import dataclass

from . import environment

#: Verify renders small study images; ten minutes is far above any measured run.
TIMEOUT_S = 600.0

#: Exit status of the child when a module the evaluator needs cannot be imported.
MISSING_MODULES = 3

#: The children's start: check the evaluator's imports (one line naming what is missing,
#: exit 3).
_CHECK = r"""
import sys
missing = []
for name in ("numpy", "OpenImageIO", "blender_phong.cli"):
    try:
        __import__(name)
    except ImportError as exc:
        missing.append(name.split(".")[0] + " (" + (str(exc).splitlines() or [""])[0] + ")")
if missing:
    print("PHONG_STUDY_MISSING " + "; ".join(missing), file=sys.stderr)
    sys.exit(3)
"""

#: The children's end: ``blender_phong.cli verify`` with the arguments in ``sys.argv[1:]``.
_VERB = r"""
from blender_phong.cli import main
sys.exit(main(["verify"] + sys.argv[1:]))
"""

#: The child: the checks, then the verb with the arguments after ``-c`` (``--check``: the
#: checks alone).
CHILD = _CHECK + r"""
if sys.argv[1:] == ["--check"]:
    sys.exit(0)
""" + _VERB

#: The child the Verify button starts before its render (:class:`WarmChild`): the checks,
#: the evaluator imported while Blender renders (numba too, where a study of ``argv[1]``
#: samples needs it: ``backend.choose``), then the verb with its arguments read from stdin,
#: one JSON list. An empty stdin (the render failed or was cancelled) ends it quietly.
WARM_CHILD = _CHECK + r"""
from blender_phong import backend
try:
    backend.choose(None, int(sys.argv[1]))  # numba's import, where the verb will choose it
except Exception:
    pass  # the verb makes the same choice and says why
line = sys.stdin.readline()
if not line.strip():
    sys.exit(0)
sys.argv[1:] = __import__("json").loads(line)
""" + _VERB


class VerifyError(Exception):
    """The evaluator could not judge the render; the message says why and what to do."""


@dataclass(frozen=True)
class VerifyResult:
    passed: bool
    max_error: float
    within_share: float
    report_path: str
    #: One line for people: "PASS: ..." or "FAIL: <the reason>".
    summary: str
    raw: dict


def eval_python():
    """The interpreter for the evaluator: ``$PHONG_STUDY_EVAL_PYTHON`` or this process's."""
    return os.environ.get("PHONG_STUDY_EVAL_PYTHON") or sys.executable


def child_env():
    """This environment plus the folder holding ``blender_phong`` on PYTHONPATH.

    Inside Blender, ``blender_phong`` comes from the extension's wheel folder, which a fresh
    Python does not search by itself; numba and llvmlite, where the platform's zip carries
    them, sit in the same folder (and their cache: ``environment.evaluator_env``).
    """
    import importlib.util
    env = dict(os.environ)
    spec = importlib.util.find_spec("blender_phong")
    if spec is not None and spec.origin:
        root = os.path.dirname(os.path.dirname(spec.origin))
        paths = [root] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
        env["PYTHONPATH"] = os.pathsep.join(dict.fromkeys(paths))
    env.setdefault("PYTHONNOUSERSITE", "1")
    env.update(environment.evaluator_env())
    return env


def _parse(stdout):
    for line in reversed(stdout.strip().splitlines()):
        line = line.strip()
        if line.startswith("{"):
            try:
                return json.loads(line)
            except json.JSONDecodeError:
                continue
    return None


def _summary(data):
    """The evaluator's one-line verdict; older evaluators without ``summary`` get one built
    from the keys they do report (which rule failed is then named as well as it can be)."""
    if isinstance(data.get("summary"), str) and data["summary"]:
        return data["summary"]
    max_abs, tol = data["max_abs"], data.get("tolerance")
    if data["passed"]:
        return f"PASS: max abs {max_abs:.3g} within {tol:g} on every judged pixel"
    judged, need = data.get("non_edge_share"), data.get("min_share")
    if judged is not None and need is not None and judged < need:
        return (f"FAIL: only {judged:.1%} of the object's pixels could be judged (the rest are "
                f"edge pixels), {need:.0%} needed")
    if tol is not None and max_abs > tol:
        return f"FAIL: max abs {max_abs:.3g} above the tolerance {tol:g}"
    return "FAIL: some pixels are outside the tolerance (see the report)"


#: Interpreters whose imports :func:`check_evaluator` has found complete in this session.
_CHECKED = set()


def _cannot_run(python, exc):
    return VerifyError(f"Could not run the evaluator with '{python}' ({exc}): set "
                       "PHONG_STUDY_EVAL_PYTHON to a Python with numpy and OpenImageIO")


def _run_child(args, timeout):
    """Run CHILD with ``args``; raises VerifyError when it cannot start or lacks a module."""
    python = eval_python()
    try:
        proc = subprocess.run([python, "-c", CHILD, *args], capture_output=True, text=True,
                              env=child_env(), timeout=timeout)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise _cannot_run(python, exc) from exc
    return proc, _stderr_lines(proc, python)


def _stderr_lines(proc, python):
    """The child's stderr lines; raises VerifyError when it lacked one of its modules."""
    lines = [s for s in proc.stderr.strip().splitlines() if s.strip()]
    if proc.returncode == MISSING_MODULES and lines and "PHONG_STUDY_MISSING" in lines[-1]:
        missing = [m.split(" (")[0] for m in lines[-1].split(" ", 1)[1].split("; ")]
        if missing == ["blender_phong"]:
            raise VerifyError(f"The evaluator (blender_phong) cannot be imported by {python}: "
                              "reinstall the Phong Study extension")
        raise VerifyError("Verify needs the evaluator's modules: " + environment.install_hint(
            [m for m in missing if m != "blender_phong"], python))
    return lines


class WarmChild:
    """Verify's child, started before the study render so that its imports (the interpreter,
    numpy, OpenImageIO, the evaluator and, for a large study, numba: 0.5-1 s) run while Blender
    renders instead of after it. ``run(args)`` hands it the verb's arguments once the render is
    in place; ``close()`` (also on leaving a ``with``) ends a child that was never handed any,
    so a failed or cancelled render leaves no process behind.

    samples : the study's pixels × anti-aliasing samples (numba is imported where the verb
    will choose it for that much work).
    """

    def __init__(self, samples: int):
        self.python = eval_python()
        try:
            self.proc = subprocess.Popen(
                [self.python, "-c", WARM_CHILD, str(int(samples))], stdin=subprocess.PIPE,
                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=child_env())
        except OSError as exc:
            raise _cannot_run(self.python, exc) from exc

    def run(self, args, timeout):
        """The verb's result as ``subprocess.run`` gives it, and its stderr lines."""
        try:
            stdout, stderr = self.proc.communicate(json.dumps(list(args)) + "\n", timeout)
        except (OSError, subprocess.TimeoutExpired, ValueError) as exc:
            self.close()
            raise _cannot_run(self.python, exc) from exc
        proc = subprocess.CompletedProcess(self.proc.args, self.proc.returncode, stdout, stderr)
        return proc, _stderr_lines(proc, self.python)

    def close(self):
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait()
        for stream in (self.proc.stdin, self.proc.stdout, self.proc.stderr):
            if stream is not None and not stream.closed:
                stream.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def check_evaluator():
    """Raise VerifyError (saying what to install) unless the evaluator's Python can import
    numpy, OpenImageIO and blender_phong. Checked once per interpreter and session, and before
    the render, so a missing module is said at once rather than after the render."""
    python = eval_python()
    if python in _CHECKED:
        return
    proc, lines = _run_child(["--check"], timeout=120)
    if proc.returncode != 0:
        raise VerifyError(f"The evaluator's Python {python} failed to start: "
                          f"{lines[-1] if lines else f'exit code {proc.returncode}'}")
    _CHECKED.add(python)


def run_verify(out_dir, tolerance, reference_exr=False, child=None):
    """Compare ``out_dir``'s render with the evaluator. tolerance: max abs error per channel;
    reference_exr: the report also gets the evaluator's float image (``--reference-exr``);
    child: a :class:`WarmChild` started earlier (else a child is started now)."""
    args = [out_dir, "--json", "--tol", repr(float(tolerance))]
    args += ["--reference-exr"] * bool(reference_exr)
    proc, lines = child.run(args, TIMEOUT_S) if child else _run_child(args, TIMEOUT_S)
    if proc.returncode not in (0, 1):
        last = lines[-1] if lines else f"exit code {proc.returncode}"
        raise VerifyError(f"The evaluator refused '{out_dir}': {last}")
    data = _parse(proc.stdout)
    keys = ("passed", "max_abs", "share_within", "report_path")
    if not isinstance(data, dict) or any(k not in data for k in keys):
        found = ", ".join(sorted(data)) if isinstance(data, dict) else "no JSON result"
        raise VerifyError(f"The evaluator's verify result lacks {', '.join(keys)} (found: "
                          f"{found}): update blender_phong and the add-on together")
    if bool(data["passed"]) != (proc.returncode == 0):
        raise VerifyError(f"The evaluator's exit code {proc.returncode} contradicts its "
                          f"result passed={data['passed']}: update blender_phong and the "
                          "add-on together")
    return VerifyResult(
        passed=bool(data["passed"]),
        max_error=float(data["max_abs"]),
        within_share=float(data["share_within"]),
        report_path=str(data["report_path"]),
        summary=_summary(data),
        raw=data,
    )
