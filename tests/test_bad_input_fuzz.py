"""Bad input at random (docs/bad-input.md, "Round two"): a valid scene.json, scene.npz, render EXR
or argument list,
mutated by hypothesis (numbers to extremes, types swapped, nesting, huge sizes, paths, bytes
cut or flipped), through ``blender-phong``. For every example:

- exit 0 (or 1 where the answer is a verdict: compare) with a finite image, or exit 2 with one
  stderr line ``blender-phong: error: ...`` and no traceback (an unexpected exception would fail
  the test: the CLI runs in this process, its error handling included);
- within a time bound (:data:`TIME_BOUND`, a bound against hangs, not a speed claim) and a
  memory limit (tests/memory_limit.py: an allocation the bounds let through fails the example
  instead of growing the process until the OOM killer ends the run);
- no file that existed changes, and every new file is inside the output the arguments name.

Each example runs in a fresh copy of the inputs. The examples are counted in the test summary
(tests/conftest.py). Inputs that reach Blender are covered by tests/blender/test_bad_input_cli.py
(``render`` here runs with a Blender interpreter that does not exist: its checks come first).
"""

from __future__ import annotations

import copy
import hashlib
import io
import json
import math
import re
import shutil
import subprocess
import tempfile
import time
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest
from console import console_script
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from study_scenes import study_scene

from blender_phong import compare, imageio
from phong_cli import cli

pytest.importorskip("OpenImageIO")

#: Seconds one example may take: a hang or a runaway allocation would exceed it many times over.
TIME_BOUND = 60.0

def fuzz(examples):
    """The property tests' settings: ``examples`` of them, no per-example deadline (the time
    bound is checked by hand, so a slow shared machine does not fail them), and the example
    folders made by a fixture that is the test's own."""
    return settings(max_examples=examples, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture,
                                           HealthCheck.too_slow])

#: Values a field may be turned into: extremes of every kind a file or a command line can hold.
NUMBERS = [0, -0.0, 1, -1, 2, 3, 0.5, 1e-320, -1e-320, 1e-300, 1e-12, 1e12, 1e100, 1e102,
           1e300, -1e300, 1.7976931348623157e308, -1.7976931348623157e308, math.nan, math.inf,
           -math.inf, 2 ** 31, 2 ** 63, 2 ** 64, 10 ** 20, 10 ** 400, -10 ** 400, 4096, 4097,
           65536, 65537, 32767, 10000, 100]
OTHERS = ["", "x", "NaN", "../../scene.npz", "/dev/zero", "/etc/passwd", "a\nb", "ü\u202e",
          None, True, False, [], {}, [1, 2, 3], [[1, 2], [3]], {"a": 1}, [0.1] * 16,
          "__DEEP__", "__DIGITS__"]
VALUES = NUMBERS + OTHERS


# --- running one example ------------------------------------------------------------------------

def snapshot(root):
    """{relative path: sha256} of every file under ``root``."""
    out = {}
    for path in sorted(Path(root).rglob("*")):
        if path.is_file() and not path.is_symlink():
            out[path.relative_to(root).as_posix()] = hashlib.sha256(path.read_bytes()).hexdigest()
    return out


def run_cli(capfd, argv):
    """(exit code, stdout, stderr, seconds) of ``blender-phong argv`` in this process; stderr at
    the file-descriptor level (C libraries write there)."""
    capfd.readouterr()
    start = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        code = cli.main([str(a) for a in argv])
    seconds = time.perf_counter() - start
    out, err = capfd.readouterr()
    for w in caught:  # what the console script would print to stderr besides its one line
        event(f"warning {w.category.__name__}: {str(w.message)[:50]} ({Path(w.filename).name})")
    return code, out, err, seconds


def assert_outcome(code, err, seconds, allowed=(0, 2)):
    # the outcome, for --hypothesis-show-statistics: how often each exit and refusal occurs
    what = re.sub(r"/\S*/phong-fuzz-[^/]+/", "", err.partition("error: ")[2])
    event(f"exit {code}" + (f": {what.split(':')[0][:40]}" if code == 2 else ""))
    assert seconds < TIME_BOUND, f"took {seconds:.0f} s"
    assert code in allowed, (code, err)
    assert "Traceback" not in err, err
    if code == 2:
        lines = err.splitlines()
        assert len(lines) == 1 and lines[0].startswith("blender-phong: error: "), err
        assert "internal error" not in err, err  # a bug (exit 2 too) is not bad input
        # every input is refused by a bound before it allocates: an allocation that failed
        # (under this test's memory limit, tests/memory_limit.py) is a hole in the bounds
        assert "Unable to allocate" not in err and "MemoryError" not in err, err


def assert_inputs_kept(root, before, outputs):
    """Every file outside ``outputs`` (the places the command was told to write) is as it
    was, and no new file appears outside them."""
    after = snapshot(root)
    outs = [Path(o).resolve() for o in outputs]

    def named(name):
        path = (Path(root) / name).resolve()
        return any(path == o or o in path.parents for o in outs)

    for name, digest in before.items():
        assert named(name) or after.get(name) == digest, f"{name} changed or went away"
    for name in set(after) - set(before):
        assert named(name), f"stray file {name}"


def assert_finite_image(path, size=None):
    # band by band, as the command line reads a render: an accepted 10-megapixel image would
    # need a few GB read whole
    with imageio.RenderFile(path) as image:
        w, h = image.size
        for y0 in range(0, h, 64):
            rgb, _ = image.band(y0, min(y0 + 64, h))
            assert np.all(np.isfinite(rgb))
    if size is not None:
        assert (w, h) == tuple(size)


# --- the valid inputs ---------------------------------------------------------------------------

@pytest.fixture(scope="module")
def valid(tmp_path_factory):
    """A small valid study folder: scene.json + scene.npz and render.exr (the evaluator's own
    image, so compare passes), and the JSON document and arrays to mutate."""
    from blender_phong.evaluate import evaluate

    folder = tmp_path_factory.mktemp("valid")
    scene = study_scene(32, 24)
    scene.save(folder / "scene.json")
    ev = evaluate(scene)
    imageio.write_exr(folder / "render.exr", ev.image, compare.evaluation_aovs(ev))
    with np.load(folder / "scene.npz") as npz:
        arrays = {k: npz[k] for k in npz.files}
    return {"folder": folder, "doc": json.loads((folder / "scene.json").read_text()),
            "arrays": arrays, "image": ev.image.astype(np.float32),
            "aovs": {k: v.astype(np.float32) for k, v in compare.evaluation_aovs(ev).items()}}


#: The memory cap the property tests give an input, counted as if the whole image were held
#: (``estimate_bytes(..., whole=True)``): so that a valid but large request (a 4000² image,
#: a resolution_percentage of 65536) is refused quickly rather than evaluated band by band
#: for minutes. The refusal it exercises is the real one (``limits.MEMORY_CAP``'s check).
BUDGET = 2 * 2**30


@pytest.fixture
def workdir(monkeypatch):
    """A function that gives each example a fresh copy of the valid study (and removes it);
    the memory cap is :data:`BUDGET` for the whole image."""
    from blender_phong import limits

    whole = limits.estimate_bytes
    monkeypatch.setattr(limits, "MEMORY_CAP", BUDGET)
    monkeypatch.setattr(limits, "estimate_bytes", lambda scene, _=False: whole(scene, True))
    made = []

    def fresh(valid):
        root = Path(tempfile.mkdtemp(prefix="phong-fuzz-"))
        made.append(root)
        shutil.copytree(valid["folder"], root / "in")
        return root

    yield fresh
    for root in made:
        shutil.rmtree(root, ignore_errors=True)


# --- scene.json ---------------------------------------------------------------------------------

def paths_of(doc, prefix=()):
    """Every path (tuple of keys and indices) into a JSON document, the root excluded."""
    out = []
    items = doc.items() if isinstance(doc, dict) else enumerate(doc) if isinstance(doc, list) \
        else ()
    for key, value in items:
        out.append(prefix + (key,))
        out += paths_of(value, prefix + (key,))
    return out


def dump(doc):
    """JSON text of ``doc``, with the markers for what json.dumps cannot write itself."""
    text = json.dumps(doc)
    text = text.replace('"__DEEP__"', "[" * 5000 + "]" * 5000)
    return text.replace('"__DIGITS__"', "9" * 5000)


@st.composite
def mutated_json(draw, doc):
    doc = json.loads(json.dumps(doc))
    duplicate = None
    for _ in range(draw(st.integers(1, 3))):
        paths = paths_of(doc)
        path = draw(st.sampled_from(paths))
        parent = doc
        for key in path[:-1]:
            parent = parent[key]
        key = path[-1]
        op = draw(st.sampled_from(["value", "value", "value", "delete", "wrap", "unknown",
                                   "duplicate"]))
        if op == "value":
            # a copy: the pool's lists and dicts must not grow with the examples
            parent[key] = copy.deepcopy(draw(st.sampled_from(VALUES)))
        elif op == "delete":
            del parent[key]
        elif op == "wrap":
            parent[key] = [parent[key]]
        elif op == "unknown" and isinstance(parent, dict):
            parent["surprise"] = copy.deepcopy(draw(st.sampled_from(VALUES)))
        elif op == "duplicate" and isinstance(parent, dict) and isinstance(key, str):
            duplicate = key
    text = dump(doc)
    if duplicate is not None:
        # the same key once more at the start of the document: JSON readers differ on which wins
        if text.startswith("{"):
            text = text.replace("{", "{" + json.dumps(duplicate) + ": 0, ", 1)
    return text


def evaluate_example(root, capfd, size=None):
    """``evaluate`` the example's scene: exit 0 with a finite image (of ``size``), or exit 2
    with one line and no output folder; and no input touched."""
    before = snapshot(root)
    out = root / "out" / "ref.exr"
    code, _, err, seconds = run_cli(capfd, ["evaluate", root / "in" / "scene.json", "-o", out])
    assert_outcome(code, err, seconds)
    if code == 0:
        assert_finite_image(out, size)
    else:
        assert not (root / "out").exists()
    assert_inputs_kept(root, before, [root / "out"])


# --- scene.npz ----------------------------------------------------------------------------------

def npy_bytes(array):
    buf = io.BytesIO()
    np.save(buf, array, allow_pickle=True)
    return buf.getvalue()


def declared_only(shape, descr="<f8"):
    """A .npy header declaring ``shape`` with no data after it."""
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": descr, "fortran_order": False,
                                               "shape": tuple(shape)})
    return buf.getvalue()


def zip_headers_patched(blob, patch):
    """``blob`` (a zip) with ``patch`` = (flags or-ed in, compression method or None) in every
    local and central header."""
    flags, method = patch
    data = bytearray(blob)
    for signature, flag_at, method_at in ((b"PK\x03\x04", 6, 8), (b"PK\x01\x02", 8, 10)):
        at = data.find(signature)
        while at >= 0:
            data[at + flag_at] |= flags
            if method is not None:
                data[at + method_at:at + method_at + 2] = method.to_bytes(2, "little")
            at = data.find(signature, at + 4)
    return bytes(data)


@st.composite
def mutated_npz(draw, arrays):
    members = {k + ".npy": npy_bytes(v) for k, v in arrays.items()}
    for _ in range(draw(st.integers(1, 3))):
        key = draw(st.sampled_from(sorted(arrays)))
        name = key + ".npy"
        a = arrays[key]
        op = draw(st.sampled_from(["dtype", "shape", "values", "delete", "declared", "unused",
                                   "garbage"]))
        if op == "dtype":
            kind = draw(st.sampled_from(["float16", "float32", "int8", "uint64", "bool",
                                         "complex128", "object", "U3", "int64", "float64"]))
            try:
                members[name] = npy_bytes(a.astype(kind))
            except (TypeError, ValueError, OverflowError):
                members[name] = npy_bytes(np.array(["x"] * a.size, dtype=kind
                                                   if kind == "U3" else object))
        elif op == "shape":
            shape = draw(st.sampled_from([(0,), (0, 3), (a.size,), (1,) + a.shape,
                                          a.shape[:-1] + (2,) if a.ndim else (2,),
                                          a.shape[::-1]]))
            flat = np.resize(a.ravel(), int(np.prod(shape, dtype=np.int64)))
            members[name] = npy_bytes(flat.reshape(shape))
        elif op == "values":
            b = a.astype(np.float64 if a.dtype.kind == "f" else a.dtype).copy()
            value = draw(st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 1e102,
                                          -1, 2 ** 62, 10 ** 9, 0]))
            index = draw(st.integers(0, max(b.size - 1, 0)))
            if b.size:
                try:
                    b.flat[index] = value
                except (OverflowError, ValueError):
                    b.flat[index] = -1
            members[name] = npy_bytes(b)
        elif op == "delete":
            members.pop(name, None)
        elif op == "declared":
            members[name] = declared_only(draw(st.sampled_from([(10 ** 12, 3), (10 ** 6, 3),
                                                                (2 ** 40,), (3, 10 ** 11)])))
        elif op == "unused":
            members["unused.npy"] = declared_only((10 ** 12, 3))
        else:
            members[name] = draw(st.binary(max_size=64))
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    blob = buf.getvalue()
    if draw(st.integers(0, 7)) == 0:  # the zip itself: a method zipfile lacks, encryption
        blob = zip_headers_patched(blob, draw(st.sampled_from([(0x1, None), (0, 99),
                                                               (0, 12), (0x41, 14)])))
    if draw(st.booleans()) and draw(st.booleans()):
        blob = blob[:draw(st.integers(0, len(blob)))]      # a truncated file
    return blob


@pytest.mark.parametrize("which", ["scene.json", "scene.npz"])
@fuzz(450)
@given(data=st.data())
def test_mutated_scene_files(valid, workdir, capfd, which, data):
    root = workdir(valid)
    if which == "scene.json":
        (root / "in" / which).write_text(data.draw(mutated_json(valid["doc"])))
    else:
        (root / "in" / which).write_bytes(data.draw(mutated_npz(valid["arrays"])))
    evaluate_example(root, capfd, None if which == "scene.json" else (32, 24))


# --- render EXR ---------------------------------------------------------------------------------

@st.composite
def exr_layout(draw, valid):
    """(channel names, pixels (H, W, C) float32, pixel format, display window, data origin)."""
    image, aovs = valid["image"], valid["aovs"]
    planes, names = [image], ["R", "G", "B"]
    if draw(st.booleans()):
        for aov, arr in aovs.items():
            planes.append(arr)
            names += [f"{aov}.R", f"{aov}.G", f"{aov}.B"]
    pixels = np.concatenate(planes, axis=2)
    op = draw(st.sampled_from(["rename", "drop", "values", "size", "format", "window", "none"]))
    fmt, full, origin = "float", None, (0, 0)
    if op == "rename":
        i = draw(st.integers(0, len(names) - 1))
        names[i] = draw(st.sampled_from(["A", "Z", "Y", "depth", "R", "", "x.y.z", "Combined.R"]))
    elif op == "drop":
        keep = draw(st.lists(st.integers(0, len(names) - 1), min_size=1, max_size=len(names),
                             unique=True))
        names = [names[k] for k in keep]
        pixels = pixels[..., keep]
    elif op == "values":
        pixels = pixels.copy()
        value = draw(st.sampled_from([np.nan, np.inf, -np.inf, 3e38, -1.0, 1e-45]))
        k = draw(st.integers(0, pixels.size - 1))
        pixels.flat[k] = value
    elif op == "size":
        h, w = draw(st.sampled_from([(1, 1), (24, 31), (23, 32), (48, 64), (24, 32)]))
        pixels = np.resize(pixels, (h, w, pixels.shape[2])).astype(np.float32)
    elif op == "format":
        fmt = draw(st.sampled_from(["half", "uint8", "uint16", "uint32"]))
    elif op == "window":
        full = draw(st.sampled_from([(100_000, 100_000), (32, 24), (64, 48), (65537, 1), (1, 1)]))
        origin = draw(st.sampled_from([(0, 0), (5, 3), (-4, -2), (40, 30)]))
    return names, pixels, fmt, full, origin


def write_exr(path, names, pixels, fmt, full, origin):
    import OpenImageIO as oiio

    h, w, c = pixels.shape
    types = {"float": oiio.FLOAT, "half": oiio.HALF, "uint8": oiio.UINT8, "uint16": oiio.UINT16,
             "uint32": oiio.UINT32}
    spec = oiio.ImageSpec(w, h, c, types[fmt])
    spec.channelnames = tuple(names)
    spec.x, spec.y = origin
    if full is not None:
        spec.full_width, spec.full_height = full
    out = oiio.ImageOutput.create(str(path))
    assert out is not None and out.open(str(path), spec), oiio.geterror()
    data = pixels if fmt in ("float", "half") else np.clip(np.nan_to_num(pixels), 0, 1)
    out.write_image(np.ascontiguousarray(data, dtype=np.float32))
    out.close()


@fuzz(300)
@given(data=st.data())
def test_mutated_render_exr(valid, workdir, capfd, data):
    root = workdir(valid)
    write_exr(root / "in" / "render.exr", *data.draw(exr_layout(valid)))
    before = snapshot(root)
    report = root / "out" / "report"
    code, _, err, seconds = run_cli(capfd, ["compare", root / "in" / "render.exr",
                                            root / "in" / "scene.json", "--report", report])
    assert_outcome(code, err, seconds, allowed=(0, 1, 2))
    if code in (0, 1):
        doc = json.loads((report / "report.json").read_text())
        assert doc["passed"] is (code == 0)
    else:
        assert not (root / "out").exists()
    assert_inputs_kept(root, before, [root / "out"])


@fuzz(30)
@given(cut=st.floats(0.0, 1.0), flips=st.lists(st.tuples(st.floats(0.0, 1.0),
                                                            st.integers(1, 255)), max_size=8))
def test_corrupt_render_bytes_through_the_console_script(valid, workdir, cut, flips):
    # Cut and flipped bytes go through the installed console script in its own process: a C
    # library that crashed on them would take this test's process down with it otherwise.
    root = workdir(valid)
    path = root / "in" / "render.exr"
    data = bytearray(path.read_bytes())
    for where, xor in flips:
        k = int(where * (len(data) - 1))
        data[k] ^= xor
    path.write_bytes(bytes(data[:max(1, int(cut * len(data)))] if cut < 0.98 else data))
    before = snapshot(root)
    start = time.perf_counter()
    proc = subprocess.run([console_script(), "compare", str(path), str(root / "in" / "scene.json"),
                           "--report", str(root / "out")], capture_output=True, text=True,
                          timeout=TIME_BOUND)
    assert_outcome(proc.returncode, proc.stderr, time.perf_counter() - start, allowed=(0, 1, 2))
    assert_inputs_kept(root, before, [root / "out"])


# --- argument lists -----------------------------------------------------------------------------

TOKENS = ["0", "-1", "1", "2", "3", "4", "16", "4096", "4097", "65536", "65537", "1e308", "nan",
          "inf", "-inf", "1e-320", "9" * 400, "", " ", "\n", "a\nb", "in/..", ".", "/dev/zero",
          "x.exr", "x.png", "x.jpg", "--", "-o", "--output", "--tol", "--report", "--json",
          "--resolution", "--samples", "--mode", "--backend", "--engine", "--demo",
          "--progress", "--no-progress", "--bogus", "flat", "osl", "eevee", "sphere", "modes",
          "ortho", "ellipsoid", "triptych", "evaluate", "compare", "verify", "demo", "render",
          "{scene}", "{render}", "{in}", "{npz}", "{out}"]


def base_argvs():
    return [
        ["evaluate", "{scene}", "-o", "{out}/a.exr"],
        ["evaluate", "{scene}", "-o", "{out}/a.png"],
        ["compare", "{render}", "{scene}", "--report", "{out}/rep", "--tol", "1e-4"],
        ["compare", "{render}", "{scene}", "--json"],
        ["verify", "{in}", "--report", "{out}/v"],
        ["demo", "modes", "-o", "{out}", "--resolution", "32", "24"],
        ["render", "--demo", "sphere", "-o", "{out}", "--resolution", "32", "24", "--samples",
         "4"],
    ]


def _is_dir(text):
    try:
        return Path(text).is_dir()
    except (OSError, ValueError):  # a name too long, a NUL
        return False


@st.composite
def mutated_argv(draw):
    argv = list(draw(st.sampled_from(base_argvs())))
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(["replace", "replace", "delete", "insert", "duplicate",
                                   "swap"]))
        i = draw(st.integers(0, max(len(argv) - 1, 0)))
        if op == "replace" and argv:
            argv[i] = draw(st.sampled_from(TOKENS))
        elif op == "delete" and argv:
            del argv[i]
        elif op == "insert":
            argv.insert(i, draw(st.sampled_from(TOKENS)))
        elif op == "duplicate" and argv:
            argv.insert(i, argv[i])
        elif op == "swap" and len(argv) > 1:
            j = draw(st.integers(0, len(argv) - 1))
            argv[i], argv[j] = argv[j], argv[i]
    return argv


def outputs_named(argv, root):
    """The places the arguments name for output: after -o/--output/--report, verify's default
    report folder, and for evaluate an output file's folder."""
    outs = []
    for k, token in enumerate(argv[:-1]):
        if token in ("-o", "--output", "--report"):
            target = Path(argv[k + 1])
            outs += [target, target.parent] if target.suffix else [target]
    if "verify" in argv:
        outs += [Path(a) / "verify" for a in argv if a and _is_dir(a)]
    return [o if o.is_absolute() else Path.cwd() / o for o in outs] + [root / "out"]


@fuzz(500)
@given(argv=mutated_argv())
def test_mutated_argument_lists(valid, workdir, capfd, monkeypatch, argv):
    root = workdir(valid)
    # Blender is out of reach: `render` requests are checked and refused before it would start.
    monkeypatch.setenv("PHONG_STUDY_BPY_PYTHON", str(root / "no-blender-python"))
    monkeypatch.setenv("PHONG_STUDY_DEMOS", str(root / "no-demos"))
    monkeypatch.chdir(root)
    names = {"{scene}": root / "in" / "scene.json", "{render}": root / "in" / "render.exr",
             "{in}": root / "in", "{npz}": root / "in" / "scene.npz", "{out}": root / "out"}
    filled = []
    for token in argv:
        for key, value in names.items():
            token = token.replace(key, str(value))
        filled.append(token)
    before = snapshot(root)
    code, out, err, seconds = run_cli(capfd, filled)
    assert_outcome(code, err, seconds, allowed=(0, 1, 2))
    if code == 1:
        assert {"compare", "verify"} & set(filled), filled   # only a verdict exits 1
    assert_inputs_kept(root, before, outputs_named(filled, root))
