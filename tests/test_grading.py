"""The grader against an independent renderer (tests/handout_renderer.py): correct images of
every demo handout pass in every format, images made with each catalogued mistake are
diagnosed as it, a correct image as nothing, and two 8-bit steps on a few pixels fail there.

The renderer reads only the handout's scene.json and OBJ files and imports nothing from
blender_phong, so a wrong handout (a matrix, a row order, a normal) shows as a failure here.
"""

import subprocess

import grading_scenes
import handout_renderer as hr
import numpy as np
import pytest
from console import console_script

from blender_phong import demo, diagnosis, grading, handout
from blender_phong.submission import evaluation_of, read_submission
from blender_phong.tolerances import display_tolerance

SIZE = (128, 72)


SCENES = grading_scenes.scenes(SIZE)


@pytest.fixture(scope="module")
def handouts(tmp_path_factory):
    """Each scene's handout, written and read back (module-wide: the diagnosis cache is
    shared, as in a class)."""
    out = {}
    for name, build in SCENES.items():
        folder = tmp_path_factory.mktemp(name) / "handout"
        handout.write_handout(build(), folder, reference=False)
        out[name] = (folder, handout.load_handout(folder))
    return out


FORMATS = [("exr", None, 8), ("pfm", None, 8), ("png", "srgb", 8), ("png", "linear", 8),
           ("png", "srgb", 16), ("png", "linear", 16), ("ppm", "srgb", 8)]


@pytest.mark.parametrize("scene", SCENES)
@pytest.mark.parametrize("fmt,encoding,bits", FORMATS)
def test_correct_render_passes(handouts, tmp_path, scene, fmt, encoding, bits):
    folder, h = handouts[scene]
    path = hr.write(tmp_path / f"student.{fmt}", hr.render(folder), encoding or "srgb", bits)
    grade = grading.grade_image(h, path, encoding=encoding)
    assert grade.verdict == "PASS", grade.summary
    assert grade.summary.startswith("PASS:")
    assert grade.within_share == 1.0 and not grade.failing.any()
    assert grade.diagnosis is None
    assert grade.space == ("linear-float" if fmt in ("exr", "pfm") else f"{encoding}-{bits}bit")


def test_the_independent_renderer_agrees_with_the_evaluator(handouts):
    """The second method agrees with the first to float32 shading precision at every pixel
    both see the same triangle at (no edge within 0.01 px)."""
    for scene, (folder, h) in handouts.items():
        ev = evaluation_of(h)
        got = hr.render(folder)
        inner = ~ev.edge
        assert np.abs(got - ev.image).max(axis=2)[inner].max() < 2e-5, scene


def _diagnosed(h, path, encoding=None):
    grade = grading.grade_image(h, path, encoding=encoding)
    return grade, grade.diagnosis


def _invisible(h, name):
    """A mistake that changes no pixel of this handout beyond the 8-bit tolerance: the
    evaluator's own image of it passes as the correct one."""
    from blender_phong import compare
    from blender_phong.submission import DisplayEvaluation, encoder

    exp = diagnosis.expected(h, diagnosis.BY_NAME[name]) if name != "flipped" else None
    ev = evaluation_of(h)
    image = ev.image[::-1] if name == "flipped" else exp.image
    enc = encoder("srgb-8bit")
    shown = np.round(enc(image) * 255) / 255
    return compare.compare(shown, DisplayEvaluation(ev, enc),
                           display_tolerance(255, "srgb")).passed()


@pytest.mark.parametrize("scene", SCENES)
@pytest.mark.parametrize("mistake", hr.MISTAKES)
@pytest.mark.parametrize("fmt", ["exr", "png"])
def test_each_mistake_is_diagnosed(handouts, tmp_path, scene, mistake, fmt):
    folder, h = handouts[scene]
    path = hr.write(tmp_path / f"student.{fmt}", hr.render(folder, [mistake]))
    grade, d = _diagnosed(h, path)
    if grade.passed:
        # the mistake changes nothing here: then the evaluator's variant must agree
        assert _invisible(h, mistake), f"{mistake} passes but its variant is visible"
        return
    assert d is not None and d.matches, (mistake, d)
    assert mistake == d.name or mistake in d.also, (mistake, d)
    assert d.share == 1.0


def test_every_mistake_is_seen_in_some_scene(handouts):
    """Each catalogued mistake is visible in at least one test scene, so the test above
    diagnoses each one at least once (none passes by being invisible everywhere)."""
    for mistake in hr.MISTAKES:
        assert not all(_invisible(h, mistake) for _, h in handouts.values()), mistake


@pytest.mark.parametrize("scene", SCENES)
def test_a_correct_image_is_diagnosed_as_nothing(handouts, tmp_path, scene):
    folder, h = handouts[scene]
    for fmt in ("exr", "png"):
        path = hr.write(tmp_path / f"ok.{fmt}", hr.render(folder))
        d = diagnosis.diagnose(h, read_submission(path))
        assert d.name == "none" and d.matches and d.share == 1.0


@pytest.mark.parametrize("encoding,mistake", [("srgb-twice", "srgb-twice"),
                                              ("linear", "no-srgb")])
def test_encoding_mistakes(handouts, tmp_path, encoding, mistake):
    folder, h = handouts["ellipsoid"]
    path = hr.write(tmp_path / "s.png", hr.render(folder), encoding)
    grade, d = _diagnosed(h, path)          # declared (by default) sRGB
    assert grade.verdict == "FAIL" and d.name == mistake and d.matches


def test_srgb_in_a_float_file(handouts, tmp_path):
    folder, h = handouts["modes"]
    img = hr.srgb(hr.render(folder).astype(np.float64)).astype(np.float32)
    grade, d = _diagnosed(h, hr.write(tmp_path / "s.exr", img))
    assert grade.verdict == "FAIL" and d.name == "srgb-applied" and d.matches


def test_truncation_is_diagnosed(handouts, tmp_path):
    import OpenImageIO as oiio

    folder, h = handouts["ellipsoid"]
    data = np.floor(hr.srgb(hr.render(folder).astype(np.float64)) * 255).astype(np.uint8)
    path = tmp_path / "t.png"
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), oiio.ImageSpec(SIZE[0], SIZE[1], 3, oiio.UINT8))
    out.write_image(data)
    out.close()
    grade, d = _diagnosed(h, path)
    assert grade.verdict == "FAIL" and d.name == "truncated" and d.matches


@pytest.mark.parametrize("combo,expect", [(["flipped", "blinn-for-phong"],
                                           "flipped+blinn-for-phong"),
                                          (["flipped", "no-specular"], "flipped+no-specular")])
def test_combined_mistakes(handouts, tmp_path, combo, expect):
    folder, h = handouts["ellipsoid"]
    grade, d = _diagnosed(h, hr.write(tmp_path / "s.exr", hr.render(folder, combo)))
    assert grade.verdict == "FAIL" and d.name == expect and d.matches


def test_pfm_written_top_row_first_is_flipped(handouts, tmp_path):
    """A PFM whose rows are in image order (top first), against its specification: the
    grader reads PFM bottom row first, so it sees the image upside down and says so."""
    folder, h = handouts["ellipsoid"]
    img = hr.render(folder)
    path = tmp_path / "s.pfm"
    with open(path, "wb") as f:
        f.write(f"PF\n{SIZE[0]} {SIZE[1]}\n-1.0\n".encode())
        f.write(np.ascontiguousarray(img, "<f4").tobytes())
    grade, d = _diagnosed(h, path)
    assert grade.verdict == "FAIL" and d.name == "flipped"


@pytest.mark.parametrize("scene", SCENES)
@pytest.mark.parametrize("encoding", ["srgb", "linear"])
def test_two_steps_on_a_few_pixels_fail_there(handouts, tmp_path, scene, encoding):
    """A correct 8-bit render with one channel of five object pixels moved by two steps fails
    at exactly those five pixels, wherever their exact values lie between two levels."""
    import OpenImageIO as oiio

    folder, h = handouts[scene]
    path = hr.write(tmp_path / "ok.png", hr.render(folder), encoding)
    data = read_submission(path, encoding).rgb
    data = np.round(data * 255).astype(np.int64)
    ev = evaluation_of(h)
    ys, xs = np.nonzero(ev.coverage)
    rng = np.random.default_rng(7)
    pick = rng.choice(len(ys), 5, replace=False)
    where = sorted(zip(xs[pick].tolist(), ys[pick].tolist()))
    for k, (x, y) in enumerate(where):
        c = k % 3
        data[y, x, c] += 2 if data[y, x, c] <= 253 else -2
    out = oiio.ImageOutput.create(str(tmp_path / "bad.png"))
    out.open(str(tmp_path / "bad.png"), oiio.ImageSpec(SIZE[0], SIZE[1], 3, oiio.UINT8))
    out.write_image(data.astype(np.uint8))
    out.close()
    grade = grading.grade_image(h, tmp_path / "bad.png", encoding=encoding)
    assert grade.verdict == "FAIL"
    assert grade.summary.startswith("FAIL: 5 pixels beyond")
    failing = sorted((int(x), int(y)) for y, x in zip(*np.nonzero(grade.failing)))
    assert failing == where
    assert grade.metrics.worst in where
    assert grade.diagnosis.name == "none"     # no mistake explains five stray pixels


def test_grade_arrays_and_json(handouts, tmp_path):
    folder, h = handouts["modes"]
    path = hr.write(tmp_path / "s.png", hr.render(folder, ["no-specular"]))
    grade = grading.grade_image(h, path)
    H, W = SIZE[1], SIZE[0]
    assert grade.expected_display.shape == grade.got_display.shape == (H, W, 3)
    assert grade.error.shape == grade.failing.shape == (H, W)
    assert grade.expected_display.dtype == np.float32 and grade.failing.dtype == bool
    assert grade.object_pixels == int(evaluation_of(h).coverage.sum())
    assert 0 < grade.within_share < 1
    doc = grade.to_dict()
    assert doc["verdict"] == "FAIL" and doc["diagnosis"]["name"] == "no-specular"
    assert doc["failing_pixels"] == int(grade.failing.sum())


# ---------------------------------------------------------------------------------------------
# the command line


def _run(*args):
    return subprocess.run([console_script(), *map(str, args)], capture_output=True, text=True)


def test_cli_handout_grade_explain(tmp_path):
    out = tmp_path / "hw"
    r = _run("handout", "modes", "-o", out, "--resolution", *SIZE)
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in out.iterdir()) == ["README.md", "meshes", "scene.json"]
    inst = tmp_path / "hw-instructor"
    assert (inst / "reference.exr").is_file() and (inst / "reference.png").is_file()
    good = hr.write(tmp_path / "good.png", hr.render(out))
    bad = hr.write(tmp_path / "bad.png", hr.render(out, ["blinn-for-phong"]))
    r = _run("grade", out, good)
    assert r.returncode == 0 and r.stdout.startswith("PASS:"), r.stdout + r.stderr
    r = _run("grade", out, bad)
    assert r.returncode == 1 and r.stdout.startswith("FAIL:")
    assert "diagnosis: blinn-for-phong" in r.stdout
    r = _run("grade", out, tmp_path / "missing.png")
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "missing.png" in r.stderr
    r = _run("explain", out, "--pixel", 64, 36, good)
    assert r.returncode == 0 and "matched nearest hit" in r.stdout, r.stdout + r.stderr
    r = _run("explain", out, "--pixel", 500, 36)
    assert r.returncode == 2 and "outside" in r.stderr
    r = _run("handout", "modes", "-o", out)
    assert r.returncode == 2 and "not an empty folder" in r.stderr


def test_cli_handout_refuses_a_spot_light(tmp_path):
    scene = demo.build("modes", SIZE)
    scene.lights[0].type = "SPOT"
    scene.save(tmp_path / "study" / "scene.json")
    r = _run("handout", tmp_path / "study", "-o", tmp_path / "hw")
    assert r.returncode == 2 and "spot light" in r.stderr
    assert not (tmp_path / "hw").exists() and not (tmp_path / "hw-instructor").exists()
