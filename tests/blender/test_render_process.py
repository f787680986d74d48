"""Process cases of ``blender-phong render``
(docs/bad-input.md#process-cases-the-exit-code-contract-everywhere), each a real console-script run
with a real bpy child:

- a signal (SIGTERM from ``kill`` or ``timeout``, SIGINT, to the CLI alone or to its whole
  group) ends the Blender child too, leaves the output folder and the temp folder as they were,
  and is exit 2 with one line naming the signal; nothing appears in the folder afterwards;
- braces in the output path (Blender's path templates, in 4.5 and 5.x) are taken literally;
- a new render into a folder removes the old verify report beside it;
- a closed stdout is exit 2 with one line, and leaves the folder as it was.
"""

from __future__ import annotations

import hashlib
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
from console import console_script

pytestmark = [pytest.mark.blender, pytest.mark.slow]

#: Large enough that the render is still running when the signal comes (measured: ~10 s in
#: bpy 4.5 on the CI machine, against ~3 s to start Blender and build the scene).
SLOW = ["--resolution", "1280", "960", "--samples", "64"]


def private_tmp(tmp_path):
    folder = tmp_path / "system-tmp"
    folder.mkdir()
    return {**os.environ, "TMPDIR": str(folder)}, folder


def state(folder):
    """{relative path: sha256} of everything under ``folder`` (folders as None)."""
    if not folder.exists():
        return None
    return {p.relative_to(folder).as_posix(): (hashlib.sha256(p.read_bytes()).hexdigest()
                                               if p.is_file() else None)
            for p in sorted(folder.rglob("*"))}


def render(out, *extra, env=None, timeout=900):
    return subprocess.run([console_script(), "render", "--demo", "sphere", "-o", str(out),
                           *extra], capture_output=True, text=True, env=env, timeout=timeout)


def descendants(pid):
    """Every process below ``pid`` (from /proc), children first."""
    parents = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            parents.setdefault(int(fields[1]), []).append(int(entry.name))
    found, todo = [], [pid]
    while todo:
        for child in parents.get(todo.pop(), []):
            found.append(child)
            todo.append(child)
    return found


def alive(pid):
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return False
    return fields[0] != "Z"


@pytest.mark.parametrize("signum, to", [
    (signal.SIGTERM, "cli"),    # `kill PID`: the case that left an orphan rendering on
    (signal.SIGINT, "cli"),
    (signal.SIGTERM, "group"),  # `timeout 5 blender-phong render ...`
    (signal.SIGINT, "group"),   # Ctrl-C in a terminal
])
@pytest.mark.parametrize("before", ["no folder", "an earlier study"])
def test_a_signal_ends_the_blender_child_and_leaves_everything_as_it_was(tmp_path, signum, to,
                                                                         before):
    out = tmp_path / "out"
    if before == "an earlier study":
        done = render(out, "--resolution", "64", "48")
        assert done.returncode == 0, done.stderr
    kept = state(out)
    env, tmp = private_tmp(tmp_path)
    proc = subprocess.Popen([console_script(), "render", "--demo", "sphere", "-o", str(out),
                             *SLOW], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env, start_new_session=True)
    deadline = time.monotonic() + 300
    while not list(out.glob(".phong_study-partial-*")):  # the render has begun
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.05)
    children = descendants(proc.pid)
    assert children  # the Blender child
    if to == "cli":
        os.kill(proc.pid, signum)
    else:
        os.killpg(proc.pid, signum)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 2, err
    name = signal.Signals(signum).name
    assert err.splitlines() == [err.strip()] and err.startswith(
        f"blender-phong: error: stopped by {name}"), err
    assert "as it was" in err
    assert not [pid for pid in children if alive(pid)]  # no orphan goes on rendering
    time.sleep(3)  # the orphan wrote its study seconds later
    assert state(out) == kept
    assert list(tmp.iterdir()) == []


@pytest.mark.parametrize("folder", ["a{b}c", "x{{y}}", "{blend_name}", "{", "}"])
def test_braces_in_the_output_path_are_taken_literally(tmp_path, folder):
    # Blender's render output path expands templates ({blend_name}); the study's is a folder
    # name like any other: the render lands exactly there, nothing else is made, and it passes
    env, tmp = private_tmp(tmp_path)
    out = tmp_path / "renders" / folder
    proc = render(out, "--resolution", "64", "48", env=env)
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in out.iterdir()) == [
        "blender.log", "render.exr", "render.json", "scene.json", "scene.npz"]
    assert [p.name for p in (tmp_path / "renders").iterdir()] == [folder]
    assert list(tmp.iterdir()) == []
    verify = subprocess.run([console_script(), "verify", str(out)], capture_output=True,
                            text=True, timeout=300)
    assert verify.returncode == 0, verify.stdout + verify.stderr


def test_a_new_render_removes_the_old_verify_report(tmp_path):
    out = tmp_path / "out"
    assert render(out, "--resolution", "64", "48").returncode == 0
    verify = subprocess.run([console_script(), "verify", str(out)], capture_output=True,
                            text=True, timeout=300)
    assert verify.returncode == 0 and (out / "verify" / "report.json").is_file()
    (out / "notes.txt").write_text("the user's own")
    proc = render(out, "--resolution", "64", "48", "--mode", "flat")
    assert proc.returncode == 0, proc.stderr
    # the PASS of the earlier render no longer sits beside the new one
    assert not (out / "verify").exists()
    assert (out / "notes.txt").read_text() == "the user's own"
    verify = subprocess.run([console_script(), "verify", str(out)], capture_output=True,
                            text=True, timeout=300)
    assert verify.returncode == 0 and (out / "verify" / "report.json").is_file()


def test_a_closed_stdout_is_one_line_and_leaves_the_folder_as_it_was(tmp_path):
    # `blender-phong render ... | head -0`: the child's first line finds the pipe closed
    env, tmp = private_tmp(tmp_path)
    out = tmp_path / "out"
    read, write = os.pipe()
    os.close(read)
    try:
        proc = subprocess.run([console_script(), "render", "--demo", "sphere", "-o", str(out),
                               "--resolution", "64", "48"], stdout=write,
                              stderr=subprocess.PIPE, text=True, env=env, timeout=900)
    finally:
        os.close(write)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("blender-phong: error: stdout was closed"), \
        proc.stderr
    assert not out.exists()
    assert list(tmp.iterdir()) == []


def test_a_killed_cli_takes_its_blender_child_with_it(tmp_path):
    # SIGKILL cannot be caught or passed on: the child dies with its parent (PR_SET_PDEATHSIG),
    # so no orphan writes a study afterwards; only the partial folder is left (nothing can
    # remove it then)
    out = tmp_path / "out"
    proc = subprocess.Popen([console_script(), "render", "--demo", "sphere", "-o", str(out),
                             *SLOW], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    deadline = time.monotonic() + 300
    while not list(out.glob(".phong_study-partial-*")):
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.05)
    children = descendants(proc.pid)
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=60)
    deadline = time.monotonic() + 10
    while [pid for pid in children if alive(pid)] and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not [pid for pid in children if alive(pid)]
    time.sleep(3)
    assert not (out / "render.exr").exists()


def test_a_blender_child_killed_outright_leaves_no_partial_folder_and_no_other_is_touched(
        tmp_path):
    # SIGKILL to the Blender child alone: it cannot discard its partial folder, so the CLI
    # removes the one its child reported making (docs/architecture.md: `partial PATH` on the
    # result channel), and nothing else in the folder: here another render's partial folder,
    # which a glob of the add-on's prefix would have taken too.
    out = tmp_path / "out"
    out.mkdir()
    other = out / ".phong_study-partial-another-run"
    other.mkdir()
    (other / "render.exr").write_bytes(b"another render, still being written")
    kept = state(out)
    proc = subprocess.Popen([console_script(), "render", "--demo", "sphere", "-o", str(out),
                             *SLOW], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    deadline = time.monotonic() + 300
    while len(list(out.glob(".phong_study-partial-*"))) < 2:  # the render has begun
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.05)
    for pid in descendants(proc.pid):
        os.kill(pid, signal.SIGKILL)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 2, err
    assert err.splitlines() == [err.strip()] and "killed by SIGKILL" in err, err
    assert state(out) == kept
