"""Process and file cases of the exit-code contract
(docs/bad-input.md#process-cases-the-exit-code-contract-everywhere): 0 PASS, 1 FAIL (a verdict, only
a verdict), 2 anything else with one line.

Here what needs no Blender render: a closed stdout on every verb, a program run as Blender that
is not Blender or dies, NPZ members zipfile cannot read, two verify runs of one folder at once,
a bug. Each runs the installed console script in a subprocess, as a user would. The render's
own cases (signals, braces in the output path, a stale report) are
tests/blender/test_render_process.py.
"""

from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from console import console_script
from study_scenes import study_scene

from blender_phong import compare, imageio
from phong_cli import demos

pytest.importorskip("OpenImageIO")


def one_error_line(stderr, *fragments):
    """The one stderr line ``blender-phong: error: ...``, naming ``fragments``; no traceback,
    no second line (Python's "Exception ignored ..." after a closed pipe, for one)."""
    lines = stderr.splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith("blender-phong: error: "), stderr
    assert "Traceback" not in stderr and "Errno" not in stderr, stderr
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


@pytest.fixture
def study(tmp_path):
    """A study folder as ``render`` leaves it (the evaluator's own image: it verifies)."""
    from blender_phong.evaluate import evaluate

    out = tmp_path / "study"
    scene = study_scene()
    scene.save(out / "scene.json")
    ev = evaluate(scene)
    imageio.write_exr(out / "render.exr", ev.image, compare.evaluation_aovs(ev))
    return out


def private_tmp(tmp_path):
    """An environment whose temp folder is a fresh folder of the test's own, to see what a
    command leaves there."""
    folder = tmp_path / "system-tmp"
    folder.mkdir()
    return {**os.environ, "TMPDIR": str(folder)}, folder


# --- a closed stdout ----------------------------------------------------------------------------

def verbs(study, tmp_path):
    return {
        "verify": ["verify", study],
        "compare": ["compare", study / "render.exr", study / "scene.json"],
        "evaluate": ["evaluate", study / "scene.json", "-o", tmp_path / "ref.exr"],
        "demo": ["demo", "ellipsoid", "-o", tmp_path / "demo", "--resolution", "16", "12"],
        "help": ["--help"],
        "version": ["--version"],
        "render-help": ["render", "--help"],
    }


@pytest.mark.parametrize("verb", ["verify", "compare", "evaluate", "demo", "help", "version",
                                  "render-help"])
def test_a_closed_stdout_is_one_line_and_exit_2(study, tmp_path, verb):
    # `blender-phong verify DIR | head -1`, with the reader already gone: every write to
    # stdout fails (EPIPE), deterministically
    read, write = os.pipe()
    os.close(read)
    try:
        proc = subprocess.run([console_script(), *map(str, verbs(study, tmp_path)[verb])],
                              stdout=write, stderr=subprocess.PIPE, text=True, timeout=300)
    finally:
        os.close(write)
    assert proc.returncode == 2, proc.stderr
    one_error_line(proc.stderr, "stdout was closed")


# --- a program run as Blender that is not Blender, or dies -------------------------------------

def fake_blender(tmp_path, name, body):
    path = tmp_path / name
    path.write_text("#!/bin/sh\n" + body + "\n")
    path.chmod(0o755)
    return str(path)


@pytest.mark.parametrize("program, fragment", [
    ("/bin/true", "exit status 0"),
    ("/bin/false", "exit status 1"),
    ("crash", "killed by SIGSEGV"),
    ("python-error", "exit status 1"),
])
@pytest.mark.parametrize("verb", ["render", "demo"])
def test_a_blender_that_is_not_blender_or_dies_is_exit_2(tmp_path, program, fragment, verb):
    if program == "crash":
        program = fake_blender(tmp_path, "blender-crash", "kill -SEGV $$")
    elif program == "python-error":  # what Blender's --python-exit-code 1 gives
        program = fake_blender(tmp_path, "blender-pyerr",
                               "echo 'Traceback (most recent call last):' >&2; exit 1")
    env, tmp = private_tmp(tmp_path)
    env["PHONG_STUDY_BLENDER"] = program
    out = tmp_path / "out"
    argv = (["render", "--demo", "sphere"] if verb == "render" else
            ["demo", next(iter(demos.demo_scripts()), "triptych")])
    proc = subprocess.run([console_script(), *argv, "-o", str(out)], capture_output=True,
                          text=True, env=env, timeout=120)
    assert proc.returncode == 2, proc.stderr  # never 0 (nothing rendered) nor 1 (a FAIL)
    stderr = proc.stderr
    if program.endswith("blender-pyerr"):  # the program's own stderr comes first
        stderr = stderr.split("\n", 1)[1]
    one_error_line(stderr, Path(program).name, fragment, "Blender")
    if verb == "render":
        assert not out.exists()
    assert list(tmp.iterdir()) == []


# --- NPZ members zipfile cannot read ------------------------------------------------------------

def patch_zip(data, *, method=None, flags=0):
    """``data`` (a zip) with every member's compression ``method`` set and ``flags`` or-ed
    into its general-purpose flags, in the local and the central headers alike."""
    data = bytearray(data)
    for signature, flag_at, method_at in ((b"PK\x03\x04", 6, 8), (b"PK\x01\x02", 8, 10)):
        at = data.find(signature)
        while at >= 0:
            old_flags, = struct.unpack_from("<H", data, at + flag_at)
            struct.pack_into("<H", data, at + flag_at, old_flags | flags)
            if method is not None:
                struct.pack_into("<H", data, at + method_at, method)
            at = data.find(signature, at + 4)
    return bytes(data)


@pytest.mark.parametrize("patch, fragment", [
    ({"method": 99}, "compression method"),
    ({"flags": 0x1}, "encrypted"),
])
def test_an_npz_member_zipfile_cannot_read_is_exit_2(study, patch, fragment):
    npz = study / "scene.npz"
    npz.write_bytes(patch_zip(npz.read_bytes(), **patch))
    with zipfile.ZipFile(npz) as zf:  # the file is what the test says it is
        info = zf.infolist()[0]
        assert info.compress_type == 99 if "method" in patch else info.flag_bits & 0x1
    proc = subprocess.run([console_script(), "verify", str(study)], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    one_error_line(proc.stderr, "scene.npz", fragment)
    assert not (study / "verify").exists()


# --- two verify runs of one folder at once ------------------------------------------------------

def test_concurrent_verify_runs_of_one_folder_all_pass(study):
    # Each run writes its report files through a temporary file of its own, renamed into place:
    # every run passes and the folder holds one complete report, whichever wrote last.
    for round_ in range(4):
        procs = [subprocess.Popen([console_script(), "verify", str(study)],
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
                 for _ in range(3)]
        results = [(*p.communicate(timeout=300), p.returncode) for p in procs]
        for out, err, code in results:
            assert code == 0 and err == "", (round_, err)
            assert out.startswith("PASS")
        report = json.loads((study / "verify" / "report.json").read_text())
        assert report["passed"] is True
        names = sorted(p.name for p in (study / "verify").iterdir())
        assert names == sorted(report["files"]), names  # no temporary file left
        for name in names:
            if name.endswith(".png") or name.endswith(".exr"):
                imageio.read_render(study / "verify" / name)  # complete images
        if round_ % 2:
            for p in (study / "verify").iterdir():
                p.unlink()
            (study / "verify").rmdir()


# --- a bug ----------------------------------------------------------------------------------------

def test_a_bug_is_exit_2_with_one_line_and_its_traceback_in_a_file(tmp_path):
    # Not exit 1 (FAIL's code, which Python gives an uncaught exception), not a traceback on
    # the terminal, not disguised as bad input: the line says it is a bug and where the
    # traceback is.
    env, tmp = private_tmp(tmp_path)
    code = ("import sys; from phong_cli import cli\n"
            "def broken(args): raise KeyError('bug')\n"
            "cli.cmd_bench = broken\n"
            "sys.exit(cli.main(['bench']))\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, timeout=120)
    assert proc.returncode == 2, proc.stderr
    line = one_error_line(proc.stderr, "internal error", "a bug", "KeyError", "report")
    saved = list(tmp.glob("blender-phong-bug-*.txt"))
    assert len(saved) == 1 and str(saved[0]) in line
    text = saved[0].read_text()
    assert "Traceback" in text and "KeyError: 'bug'" in text and "broken" in text
