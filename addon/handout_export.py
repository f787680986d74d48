"""Export Handout from the UI: the study's scene as a handout for students' own renderers.

The scene is exported from the render depsgraph as a study render exports it (``export``), into a
temporary study folder; then ``blender-phong handout`` runs in the evaluator's Python (a child
process, as Verify's evaluator does: PyPI's OpenImageIO never loads into Blender) and writes
the handout folder and, beside it, the instructor's references (docs/handout-format.md).
"""

import os
import shutil
import subprocess
import tempfile

from . import export, verify

#: The handout folder inside the study's output folder (then handout-2, handout-3, ...).
HANDOUT_SUBDIR = "handout"

TIMEOUT_S = 600.0


class HandoutExportError(Exception):
    """The handout could not be written; the message says why and what to do."""


def fresh_folder(base):
    """The first of base/handout, base/handout-2, ... that exists neither as a handout nor as
    its instructor's folder."""
    k = 1
    while True:
        name = HANDOUT_SUBDIR if k == 1 else f"{HANDOUT_SUBDIR}-{k}"
        path = os.path.join(base, name)
        if not os.path.lexists(path) and not os.path.lexists(path + "-instructor"):
            return path
        k += 1


def export_handout(scene, base):
    """Write a handout of ``scene`` into a fresh folder of ``base``; returns its path. Raises
    HandoutExportError (or export.ExportError) naming the problem; a failed export leaves
    nothing behind."""
    study = export.render_scene(scene)  # what a final render shows (addon/visibility.py)
    out = fresh_folder(base)
    tmp = tempfile.mkdtemp(prefix="phong-study-handout-")
    try:
        study.save(os.path.join(tmp, "scene.json"))
        python = verify.eval_python()
        try:
            proc = subprocess.run([python, "-m", "blender_phong.cli", "--no-progress",
                                   "handout", tmp, "-o", out], capture_output=True, text=True,
                                  env=verify.child_env(), timeout=TIMEOUT_S)
        except (OSError, subprocess.TimeoutExpired) as exc:
            raise HandoutExportError(f"Could not run the evaluator with '{python}' ({exc}): "
                                     "set PHONG_STUDY_EVAL_PYTHON to a Python with numpy and "
                                     "OpenImageIO") from exc
        if proc.returncode != 0:
            lines = [s for s in proc.stderr.strip().splitlines() if s.strip()]
            reason = lines[-1] if lines else f"exit code {proc.returncode}"
            raise HandoutExportError(reason.removeprefix("blender-phong: error: "))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out

