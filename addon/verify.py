"""Run the evaluator's ``verify`` verb in a plain Python process and read its JSON result.

Why a subprocess: the evaluator reads EXRs through OpenImageIO, and Blender's bundled
OpenImageIO and PyPI's are ABI-incompatible in one process. Inside Blender the child is
Blender's own Python (it has numpy and OpenImageIO); with the bpy wheel it is the venv's Python.
``$PHONG_STUDY_EVAL_PYTHON`` overrides the interpreter.

Contract with ``blender_phong.cli``: ``python -m blender_phong.cli verify OUT_DIR --json
--tol T`` prints one JSON object on stdout and exits 0 (within tolerance), 1 (outside) or 2
(bad input, one line on stderr).
"""

import json
import os
import subprocess
import sys
from dataclasses import dataclass

#: Verify renders small study images; a minute is far above any measured run.
TIMEOUT_S = 600.0

# The result keys the CLI may use; the first present wins.
_MAX_KEYS = ("max_abs_error", "max_error", "max_abs")
_SHARE_KEYS = ("within_share", "share_within", "within_tolerance_share", "share_within_tol")
_REPORT_KEYS = ("report_path", "report", "report_json", "report_dir")


class VerifyError(Exception):
    """The evaluator could not judge the render; the message says why and what to do."""


@dataclass(frozen=True)
class VerifyResult:
    passed: bool
    max_error: float
    within_share: float
    report_path: str
    raw: dict


def eval_python():
    """The interpreter for the evaluator: ``$PHONG_STUDY_EVAL_PYTHON`` or this process's."""
    return os.environ.get("PHONG_STUDY_EVAL_PYTHON") or sys.executable


def _child_env():
    """This environment plus the folder holding ``blender_phong`` on PYTHONPATH.

    Inside Blender, ``blender_phong`` comes from the extension's wheel folder, which a fresh
    Python does not search by itself.
    """
    import importlib.util
    env = dict(os.environ)
    spec = importlib.util.find_spec("blender_phong")
    if spec is not None and spec.origin:
        root = os.path.dirname(os.path.dirname(spec.origin))
        paths = [root] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
        env["PYTHONPATH"] = os.pathsep.join(dict.fromkeys(paths))
    env.setdefault("PYTHONNOUSERSITE", "1")
    return env


def _first(data, keys, what):
    for key in keys:
        if key in data:
            return data[key]
    raise VerifyError(f"The evaluator's verify result has no {what} (keys: "
                      f"{', '.join(sorted(data))}): update blender_phong and the add-on together")


def _parse(stdout):
    for line in reversed(stdout.strip().splitlines()):
        line = line.strip()
        if line.startswith("{"):
            try:
                return json.loads(line)
            except json.JSONDecodeError:
                continue
    try:
        return json.loads(stdout)
    except json.JSONDecodeError:
        return None


def run_verify(out_dir, tolerance):
    """Compare ``out_dir``'s render with the evaluator. tolerance: max abs error per channel."""
    cmd = [eval_python(), "-m", "blender_phong.cli", "verify", out_dir, "--json",
           "--tol", repr(float(tolerance))]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, env=_child_env(),
                              timeout=TIMEOUT_S)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise VerifyError(f"Could not run the evaluator with '{cmd[0]}' ({exc}): set "
                          "PHONG_STUDY_EVAL_PYTHON to a Python with blender_phong") from exc
    if proc.returncode not in (0, 1):
        lines = [s for s in proc.stderr.strip().splitlines() if s.strip()]
        last = lines[-1] if lines else f"exit code {proc.returncode}"
        raise VerifyError(f"The evaluator refused '{out_dir}': {last}")
    data = _parse(proc.stdout)
    if not isinstance(data, dict):
        raise VerifyError(f"The evaluator printed no JSON result for '{out_dir}': update "
                          "blender_phong and the add-on together")
    report = data.get(next((k for k in _REPORT_KEYS if k in data), ""), "")
    return VerifyResult(
        passed=proc.returncode == 0,
        max_error=float(_first(data, _MAX_KEYS, "max error")),
        within_share=float(_first(data, _SHARE_KEYS, "share within tolerance")),
        report_path=str(report or ""),
        raw=data,
    )
