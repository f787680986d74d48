"""Band by band (docs/performance.md#memory-by-image-size-the-verbs-band-by-band): the command line
evaluates, reads, judges and writes a band of rows at a time (``evaluate.bands``,
``imageio.RenderFile``, ``compare.compare_bands``, ``compare.ReportWriter``,
``blender_phong.stream``), so its memory does not grow with the image. Each band-by-band piece gives
what the whole-image one gives, bit for bit (the verdict's RMSE to rounding: its sum is formed band
by band), and the memory is measured here as a ratio within one run: 9× the pixels, about the same
peak."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from console import console_script

from blender_phong import compare, demo, evaluate, imageio, limits, raster, transform

pytest.importorskip("OpenImageIO")


@pytest.fixture
def small_strips(monkeypatch):
    """Bands of 5 rows of a 96-pixel-wide image, on two threads."""
    monkeypatch.setattr(raster, "STRIP_PIXELS", 96 * 5)
    monkeypatch.setenv("PHONG_STUDY_THREADS", "2")


def _scene():
    return demo.build("ellipsoid", resolution=(96, 72))


def test_bands_put_together_are_the_evaluation(small_strips):
    sc = _scene()
    whole = evaluate.evaluate(sc)
    bands = list(evaluate.bands(sc))
    assert len(bands) == 15 and [b.row0 for b in bands] == list(range(0, 72, 5))
    for name in ("image", "ambient", "diffuse", "specular", "coverage", "edge", "triangle",
                 "object", "ambiguous"):
        np.testing.assert_array_equal(np.concatenate([getattr(b, name) for b in bands]),
                                      getattr(whole, name), name)
    # the candidates too, in the same order, each band's pixels its own
    cand = whole.candidates
    pixel = np.concatenate([b.candidates.pixel + b.row0 * 96 for b in bands])
    np.testing.assert_array_equal(pixel, cand.pixel)
    for name in ("image", "ambient", "diffuse", "specular", "triangle", "kind"):
        np.testing.assert_array_equal(np.concatenate([getattr(b.candidates, name)
                                                      for b in bands]), getattr(cand, name))
    assert all(len(b.candidates) and b.candidates.pixel.max() < 5 * 96 for b in bands[4:10])


def test_float32_ranges_of_a_band_are_the_whole_images(small_strips):
    sc = _scene()
    whole = evaluate.evaluate(sc)
    band = list(evaluate.bands(sc))[7]
    local = np.flatnonzero(band.coverage.reshape(-1))
    assert len(local) > 50
    a = band.float32_ranges(local)
    b = whole.float32_ranges(local + band.row0 * 96)
    np.testing.assert_array_equal(a.pixel + band.row0 * 96, b.pixel)
    for name in evaluate.TERM_NAMES:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        for lo_hi in (0, 1):
            np.testing.assert_array_equal(a.bounds(name)[lo_hi], b.bounds(name)[lo_hi])


def _flawed_render(ev):
    """The evaluation with noise on a fifth of the pixels, a NaN and a wrong patch."""
    rng = np.random.default_rng(7)
    img = ev.image + rng.normal(0, 3e-4, ev.image.shape) * \
        (rng.random(ev.image.shape[:2]) < 0.2)[..., None]
    img[3, 4] = np.nan
    img[40:44, 30:50] += 0.01
    # pixels showing another candidate than the nearest hit's (an edge band's triangle)
    cand = ev.candidates
    flat = img.reshape(-1, 3)
    other = np.abs(cand.image - ev.image.reshape(-1, 3)[cand.pixel]).max(axis=1) > 1e-3
    flat[cand.pixel[other]] = cand.image[other]
    assert other.sum() >= 3
    return img, {k: v + 1e-5 for k, v in compare.evaluation_aovs(ev).items()}


def test_compare_bands_is_compare_and_its_report_the_same_files(small_strips, tmp_path):
    sc = _scene()
    whole = evaluate.evaluate(sc)
    img, aovs = _flawed_render(whole)
    tol = 1e-4
    expect = compare.compare(img, whole, tol, aovs=aovs)
    writer = compare.ReportWriter(tmp_path / "bands", 96, 72, tol, imageio.AOV_NAMES,
                                  reference_exr=True)
    got = compare.compare_bands(
        ((img[b.row0:b.row0 + 5], {k: v[b.row0:b.row0 + 5] for k, v in aovs.items()}, b)
         for b in evaluate.bands(sc)), tol, on_band=writer.add)
    for m, e in [(got, expect), *((got.aovs[k], expect.aovs[k]) for k in expect.aovs)]:
        d, f = m.to_dict(), e.to_dict()
        assert d.pop("rmse") == pytest.approx(f.pop("rmse"), rel=1e-12)
        assert d.pop("psnr") == pytest.approx(f.pop("psnr"), rel=1e-12)
        assert d.pop("background_rmse") == pytest.approx(f.pop("background_rmse"), rel=1e-12)
        d.pop("aovs", None), f.pop("aovs", None)
        assert d == f
    assert not got.passed() and got.nonfinite == 1 and got.second_candidate_pixels > 0
    assert got.summary() == expect.summary()
    doc = compare.report(got)
    writer.finish(doc, images=True)
    compare.write_report(tmp_path / "whole", img, whole, expect, doc, images=True,
                         reference_exr=True)
    for name in ("diff.png", "render.png", "reference.png", "reference.exr"):
        a = imageio.read_layers(tmp_path / "bands" / name)[0]
        b = imageio.read_layers(tmp_path / "whole" / name)[0]
        assert a.keys() == b.keys()
        for layer in a:
            np.testing.assert_array_equal(a[layer], b[layer], f"{name} {layer}")
    assert json.loads((tmp_path / "bands" / "report.json").read_text()) == \
        json.loads((tmp_path / "whole" / "report.json").read_text())
    with pytest.raises(ValueError, match="band by band"):
        got.counts(2 * tol)  # the per-pixel errors went with their bands


def test_a_passing_compare_keeps_no_pictures_and_an_aborted_one_leaves_nothing(tmp_path):
    sc = demo.build("modes", resolution=(64, 40))
    ev = evaluate.evaluate(sc)
    writer = compare.ReportWriter(tmp_path / "r", 64, 40, 1e-4, imageio.AOV_NAMES)
    m = compare.compare_bands([(ev.image, None, ev)], 1e-4, on_band=writer.add)
    written = writer.finish(compare.report(m))
    assert m.passed() and sorted(p.name for p in written) == ["diff.png", "report.json"]
    assert sorted(p.name for p in (tmp_path / "r").iterdir()) == ["diff.png", "report.json"]
    writer = compare.ReportWriter(tmp_path / "s", 64, 40, 1e-4, imageio.AOV_NAMES)
    writer.add(ev.image[:8], ev, compare.judge(ev.image, ev.image))  # a band, then it stops
    writer.abort()
    assert list((tmp_path / "s").iterdir()) == []


def _bordered_exr(path, full, origin, pixels, names):
    import OpenImageIO as oiio

    h, w, c = pixels.shape
    spec = oiio.ImageSpec(w, h, c, oiio.FLOAT)
    spec.channelnames = tuple(names)
    spec.x, spec.y = origin
    spec.full_width, spec.full_height = full
    spec.attribute("compression", "zip")
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), spec)
    out.write_image(np.ascontiguousarray(pixels, np.float32))
    out.close()


@pytest.mark.parametrize("origin", [(0, 0), (5, 3), (-4, -2), (20, 30)])
def test_a_render_read_band_by_band_is_the_render(tmp_path, monkeypatch, origin):
    # a border render's data window anywhere in (or out of) the image, AOVs, and the file
    # read a few rows at a time
    monkeypatch.setattr(imageio, "READ_BYTES", 3 * 15 * 4 * 32)
    rng = np.random.default_rng(3)
    names = ["R", "G", "B", "A"] + [f"ViewLayer.{a}.{c}" for a in ("diffuse", "specular")
                                    for c in "RGB"]
    path = tmp_path / "r.exr"
    _bordered_exr(path, (32, 24), origin, rng.random((19, 27, len(names))), names)
    whole = imageio.read_render(path)
    with imageio.RenderFile(path) as f:
        assert f.size == (32, 24) and set(f.aov_layers) == {"diffuse", "specular"}
        parts = [f.band(y0, min(y0 + 7, 24)) for y0 in range(0, 24, 7)]
    np.testing.assert_array_equal(np.concatenate([p[0] for p in parts]), whole.rgb)
    for name, arr in whole.aovs.items():
        np.testing.assert_array_equal(np.concatenate([p[1][name] for p in parts]), arr)


def test_band_by_band_the_estimate_does_not_grow_with_the_image():
    big, small = demo.build("modes", (10000, 10000)), demo.build("modes", (1920, 1080))
    assert limits.estimate_bytes(big) == limits.estimate_bytes(small) < limits.MEMORY_CAP
    assert limits.evaluation_refusal(65536, 65536, 1_000_000) is None
    # the whole image at once is another matter: 100 Mpixel of float64 outputs
    with pytest.raises(evaluate.ResolutionTooLarge, match="MEMORY_CAP"):
        evaluate.check_memory(big, whole=True)
    assert transform.image_size(big.camera) == (10000, 10000)


def _peak_mb(argv):
    """Peak RSS (MB) of one child process, and its exit code."""
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    err = proc.stderr.read().decode(errors="replace")
    proc.stderr.close()
    assert os.waitstatus_to_exitcode(status) == 0, err
    return usage.ru_maxrss / 1024


@pytest.mark.slow
def test_nine_times_the_pixels_cost_about_the_same_memory():
    # measured, not assumed: the verbs' peak memory at 2048² and at 6144² (9x the pixels) in
    # child processes of one run. Before band by band, 3072² needed ~2 GB for demo and ~4 GB
    # for compare (docs/performance.md#memory-by-image-size-the-verbs-band-by-band). Both
    # sizes are larger than what the pipeline holds at once (strips on the workers, a band
    # read ahead, bands queued for the report's writer: about 16 strips of
    # raster.STRIP_PIXELS); a 1024² image is smaller than that, so it costs less (measured:
    # compare 422 MB at 1024², 592 at 2048², 641 at 3072², 672 at 6144²).
    exe = console_script()
    root = Path(tempfile.mkdtemp(prefix="phong-bands-"))
    try:
        peaks = {}
        for side in (2048, 6144):
            folder = root / str(side)
            folder.mkdir()
            demo.build("modes", (side, side)).save(folder / "scene.json")
            peaks["demo", side] = _peak_mb([exe, "--no-progress", "demo", "modes", "-o",
                                            str(folder / "demo"), "--resolution", str(side),
                                            str(side)])
            shutil.copy(folder / "demo" / "modes.exr", folder / "render.exr")
            peaks["compare", side] = _peak_mb([exe, "--no-progress", "compare",
                                               str(folder / "render.exr"),
                                               str(folder / "scene.json"), "--report",
                                               str(folder / "report")])
        for verb in ("demo", "compare"):
            assert peaks[verb, 6144] < 1.5 * peaks[verb, 2048], (peaks, sys.platform)
    finally:
        shutil.rmtree(root, ignore_errors=True)


def test_a_write_that_fails_on_the_writing_thread_fails_the_report_and_leaves_nothing(
        tmp_path, monkeypatch):
    # the report's images are written on a thread of their own: its error reaches the caller
    # (at the next band or at finish) and the folder is left as it was
    sc = demo.build("modes", resolution=(64, 40))
    ev = evaluate.evaluate(sc)
    writes = []

    def failing(self, image, *, encode=True):
        writes.append(self.path.name)
        raise imageio.ImageError(f"{self.path}: cannot write (disk full)")

    monkeypatch.setattr(imageio.PngWriter, "write", failing)
    writer = compare.ReportWriter(tmp_path / "r", 64, 40, 1e-4, imageio.AOV_NAMES)
    m = compare.compare_bands([(ev.image, None, ev)], 1e-4, on_band=writer.add)
    with pytest.raises(imageio.ImageError, match="disk full"):
        writer.finish(compare.report(m), images=True)
    assert writes == ["diff.png"]         # the calls after the failing one were dropped
    assert list((tmp_path / "r").iterdir()) == []
