"""Image I/O (OpenImageIO), the comparison metrics, the heat-map and the report.

Metrics are checked against hand-computed numbers on small synthetic images; the file readers
against files in each layout Blender writes (4.5: one part with every pass; 5.x: one part per
pass), built here with OpenImageIO and, in the slow tests, rendered by real Blender.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import textwrap
from dataclasses import dataclass, field

import numpy as np
import pytest
from study_scenes import study_scene

from blender_phong import compare, imageio
from blender_phong.evaluate import Candidates
from blender_phong.tolerances import CYCLES_MAX_ABS, EEVEE_MAX_ABS

oiio = pytest.importorskip("OpenImageIO")


@dataclass
class FakeEvaluation:
    """The fields of evaluate.Evaluation that compare uses, for hand-made images."""

    image: np.ndarray
    coverage: np.ndarray
    edge: np.ndarray
    ambient: np.ndarray | None = None
    diffuse: np.ndarray | None = None
    specular: np.ndarray | None = None
    candidates: Candidates = field(default_factory=Candidates.empty)
    triangle: np.ndarray | None = None
    object_names: tuple = ()
    offsets: np.ndarray | None = None
    timings: dict = field(default_factory=dict)
    evaluations: dict = field(default_factory=dict)


def candidates_at(pixels, image, ambient=None, diffuse=None, specular=None, triangle=-1):
    """Candidate rows at flat ``pixels`` with colours (k, 3) (terms default to zero)."""
    k = len(pixels)
    zero = np.zeros((k, 3))
    return Candidates(np.asarray(pixels, np.int64), np.asarray(image, float),
                      zero if ambient is None else ambient, zero if diffuse is None else diffuse,
                      zero if specular is None else specular, np.full(k, triangle, np.int64),
                      np.full(k, 2, np.int8))


def disc(h=200, w=300, value=0.5):
    """A disc of ``value`` on black, as one object of 2 "triangles" (left and right half).
    The pixels whose centre is within 0.05 px of its rim have a second candidate, the other
    side's colour (the background inside the rim, the disc outside it), as a real evaluation
    has at a silhouette."""
    yy, xx = np.mgrid[0:h, 0:w]
    r = np.hypot(xx - w / 2 + 0.5, yy - h / 2 + 0.5)
    coverage = r < h / 3
    edge = np.abs(r - h / 3) < 0.05
    image = np.zeros((h, w, 3))
    image[coverage] = value
    flat = np.flatnonzero(edge)
    other = np.where(coverage.reshape(-1)[flat, None], 0.0, value) * np.ones(3)
    triangle = np.where(coverage, (xx >= w / 2).astype(np.int64), -1)
    return FakeEvaluation(image=image, coverage=coverage, edge=edge, ambient=image * 0.1,
                          diffuse=image * 0.6, specular=image * 0.3,
                          candidates=candidates_at(flat, other, other * 0.1, other * 0.6,
                                                   other * 0.3),
                          triangle=triangle, object_names=("Disc",),
                          offsets=np.array([0, 2]))


def write_channels(path, planes, names, *, parts=None):
    """Write float32 channels with OpenImageIO; ``parts`` (list of channel counts) writes a
    multi-part EXR, one part per group, as Blender 5.x does."""
    h, w = planes.shape[:2]
    groups = parts or [planes.shape[2]]
    specs, start = [], 0
    for n in groups:
        spec = oiio.ImageSpec(w, h, n, oiio.FLOAT)
        spec.channelnames = tuple(names[start:start + n])
        specs.append((spec, planes[..., start:start + n]))
        start += n
    out = oiio.ImageOutput.create(str(path))
    if len(specs) == 1:
        assert out.open(str(path), specs[0][0])
        assert out.write_image(np.ascontiguousarray(specs[0][1], dtype=np.float32))
    else:
        assert out.open(str(path), [s for s, _ in specs])
        for i, (spec, data) in enumerate(specs):
            if i:
                assert out.open(str(path), spec, "AppendSubimage")
            assert out.write_image(np.ascontiguousarray(data, dtype=np.float32))
    assert out.close()


def blender_layout(rng, h=6, w=8):
    """Combined RGBA + three colour AOVs (RGBA, as Blender writes colour AOVs)."""
    passes = {k: rng.random((h, w, 4), dtype=np.float32)
              for k in ("Combined", "ambient", "diffuse", "specular")}
    names = [f"ViewLayer.{k}.{c}" for k in passes for c in "RGBA"]
    return passes, np.concatenate(list(passes.values()), axis=2), names


# ---------------------------------------------------------------------------------------------
# reading and writing


def test_importing_imageio_does_not_load_openimageio():
    code = "import sys, blender_phong.imageio, blender_phong.compare, blender_phong.cli; " \
           "print('OpenImageIO' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"


def test_exr_round_trip_with_aovs_is_exact_in_float32(tmp_path):
    rng = np.random.default_rng(1)
    img = rng.random((5, 7, 3)) * 3
    aovs = {"ambient": img * 0.1, "diffuse": img * 0.5, "specular": img * 0.4}
    imageio.write_exr(tmp_path / "ref.exr", img, aovs)
    back = imageio.read_render(tmp_path / "ref.exr")
    assert back.size == (7, 5)
    assert back.combined == ""
    np.testing.assert_array_equal(back.rgb, img.astype(np.float32))
    assert set(back.aovs) == set(aovs)
    for k, v in aovs.items():
        np.testing.assert_array_equal(back.aovs[k], v.astype(np.float32))
    assert not back.srgb_decoded


def test_reads_blender_45_single_part_multilayer(tmp_path):
    passes, planes, names = blender_layout(np.random.default_rng(2))
    # EXR stores channels sorted by name; write them scrambled to prove the reader reorders.
    order = np.random.default_rng(3).permutation(len(names))
    write_channels(tmp_path / "ml.exr", planes[..., order], [names[i] for i in order])
    img = imageio.read_render(tmp_path / "ml.exr")
    assert img.combined == "ViewLayer.Combined"
    assert img.channels["ViewLayer.Combined"] == ("R", "G", "B", "A")
    np.testing.assert_array_equal(img.rgb, passes["Combined"][..., :3])
    for k in ("ambient", "diffuse", "specular"):
        np.testing.assert_array_equal(img.aovs[k], passes[k][..., :3])


def test_reads_blender_5_multi_part_multilayer(tmp_path):
    passes, planes, names = blender_layout(np.random.default_rng(4))
    write_channels(tmp_path / "mp.exr", planes, names, parts=[4, 4, 4, 4])
    img = imageio.read_render(tmp_path / "mp.exr")
    assert img.combined == "ViewLayer.Combined"
    np.testing.assert_array_equal(img.rgb, passes["Combined"][..., :3])
    np.testing.assert_array_equal(img.aovs["specular"], passes["specular"][..., :3])


def test_combined_is_found_whatever_comes_first(tmp_path):
    rng = np.random.default_rng(5)
    planes = rng.random((3, 4, 7), dtype=np.float32)
    names = ["ViewLayer.Depth.Z", "ViewLayer.Normal.X", "ViewLayer.Normal.Y",
             "ViewLayer.Normal.Z", "ViewLayer.Combined.R", "ViewLayer.Combined.G",
             "ViewLayer.Combined.B"]
    write_channels(tmp_path / "x.exr", planes, names, parts=[1, 3, 3])
    img = imageio.read_render(tmp_path / "x.exr")
    assert img.combined == "ViewLayer.Combined"
    np.testing.assert_array_equal(img.rgb, planes[..., 4:7])
    assert img.aovs == {}


def test_no_combined_layer_is_a_clear_error(tmp_path):
    planes = np.zeros((3, 4, 6), dtype=np.float32)
    names = ["a.Normal.X", "a.Normal.Y", "a.Normal.Z", "a.Vector.X", "a.Vector.Y", "a.Vector.Z"]
    write_channels(tmp_path / "x.exr", planes, names)
    with pytest.raises(imageio.ImageError, match=r"x\.exr: no Combined .*a\.Normal, a\.Vector"):
        imageio.read_render(tmp_path / "x.exr")


def test_png_is_srgb_encoded_8bit_and_decoded_on_reading(tmp_path):
    # sRGB 0.6 is byte 153 exactly; its linear value by the IEC 61966-2-1 formula:
    lin = ((0.6 + 0.055) / 1.055) ** 2.4
    img = np.array([[[lin, 0.0, 1.0], [0.002, 2.0, -1.0]]])  # also the linear toe and clipping
    imageio.write_png(tmp_path / "a.png", img)
    inp = oiio.ImageInput.open(str(tmp_path / "a.png"))
    raw = inp.read_image(oiio.UINT8)
    inp.close()
    assert raw.tolist() == [[[153, 0, 255], [round(0.002 * 12.92 * 255), 255, 0]]]
    back = imageio.read_render(tmp_path / "a.png")
    assert back.srgb_decoded
    assert back.rgb[0, 0, 0] == pytest.approx(lin, abs=1e-6)


def test_srgb_encode_decode_are_inverse():
    x = np.linspace(0, 1, 1001)
    np.testing.assert_allclose(imageio.srgb_decode(imageio.srgb_encode(x)), x, atol=1e-12)
    # the two pieces meet: continuity at the threshold
    assert imageio.srgb_encode(0.0031308) == pytest.approx(0.04045, abs=1e-5)


def test_write_replaces_an_existing_file_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "ref.exr"
    imageio.write_exr(target, np.zeros((2, 2, 3)))
    imageio.write_exr(target, np.ones((2, 2, 3)))
    assert imageio.read_render(target).rgb.min() == 1.0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ref.exr"]


def test_missing_file_is_an_image_error(tmp_path):
    with pytest.raises(imageio.ImageError, match=r"nope\.exr: no such image file"):
        imageio.read_render(tmp_path / "nope.exr")


def test_non_image_file_is_an_image_error(tmp_path):
    (tmp_path / "notes.exr").write_text("these are notes, not pixels\n")
    with pytest.raises(imageio.ImageError, match=r"notes\.exr: cannot read as an image"):
        imageio.read_render(tmp_path / "notes.exr")


@pytest.mark.parametrize("keep", [0.5, 0.9, 300])
def test_truncated_exr_is_an_image_error(tmp_path, keep):
    imageio.write_exr(tmp_path / "full.exr", np.random.default_rng(6).random((64, 48, 3)))
    data = (tmp_path / "full.exr").read_bytes()
    cut = keep if isinstance(keep, int) else int(len(data) * keep)
    (tmp_path / "cut.exr").write_bytes(data[:cut])
    with pytest.raises(imageio.ImageError, match=r"cut\.exr: ") as info:
        imageio.read_render(tmp_path / "cut.exr")
    assert "\n" not in str(info.value)


def test_truncated_exr_prints_nothing_on_stderr(tmp_path):
    # The OpenEXR C++ reader writes corrupt-chunk messages to fd 2 itself; the CLI promises a
    # single line there, so the reader must keep quiet. Checked in a fresh process (fd level).
    imageio.write_exr(tmp_path / "full.exr", np.random.default_rng(7).random((64, 48, 3)))
    data = (tmp_path / "full.exr").read_bytes()
    (tmp_path / "cut.exr").write_bytes(data[:len(data) // 2])
    code = textwrap.dedent(f"""
        from blender_phong import imageio
        try:
            imageio.read_render({str(tmp_path / 'cut.exr')!r})
        except imageio.ImageError as e:
            print("refused")
        """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.stdout.strip() == "refused"
    assert proc.stderr == ""


def test_folder_is_an_image_error(tmp_path):
    with pytest.raises(imageio.ImageError, match="is a folder"):
        imageio.read_render(tmp_path)


def test_unwritable_destination_is_an_image_error(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(imageio.ImageError, match="cannot create the folder"):
        imageio.write_exr(tmp_path / "file" / "ref.exr", np.zeros((2, 2, 3)))
    with pytest.raises(imageio.ImageError, match=r"\(H, W, 3\)"):
        imageio.write_exr(tmp_path / "ref.exr", np.zeros((2, 2)))


# ---------------------------------------------------------------------------------------------
# metrics


def test_identical_images_pass_with_zero_error():
    ev = disc()
    m = compare.compare(ev.image, ev, tol=1e-4)
    assert m.max_abs == 0.0 and m.rmse == 0.0 and math.isinf(m.psnr)
    assert m.within == m.object_pixels == int(ev.coverage.sum()) > 0
    assert m.background_pixels == int((~ev.coverage).sum())
    assert m.object_pixels + m.background_pixels == ev.coverage.size   # nothing left out
    assert m.passed() and m.rule() is None
    assert m.candidate_pixels == int(ev.edge.sum()) and m.second_candidate_pixels == 0


def test_metrics_match_hand_computation():
    ev = disc()
    judged = np.argwhere(ev.coverage & ~ev.edge)
    n = int(ev.coverage.sum())
    render = ev.image.copy()
    # k pixels off by d in the red channel only, one pixel off by D in blue
    k, d, D = 5, 3e-4, 2e-3
    for y, x in judged[:k]:
        render[y, x, 0] += d
    yb, xb = judged[k]
    render[yb, xb, 2] -= D
    m = compare.compare(render, ev, tol=1e-3)
    assert m.max_abs == pytest.approx(D, rel=1e-12)
    assert m.worst == (int(xb), int(yb))
    assert m.worst_triangle == ("Disc", int(xb >= 150))
    rmse = math.sqrt((k * d * d + D * D) / (3 * n))
    assert m.rmse == pytest.approx(rmse, rel=1e-9)
    assert m.psnr == pytest.approx(20 * math.log10(1 / rmse), rel=1e-9)
    assert m.within == n - 1  # only the D pixel exceeds 1e-3
    assert m.share_within == pytest.approx((n - 1) / n)
    assert m.rule() == "beyond_tolerance"
    # with a tolerance below d, the k + 1 changed pixels are outside: recounted exactly
    obj, bg = m.shares(1e-4)
    assert obj == pytest.approx((n - k - 1) / n) and bg == 1.0
    assert m.counts(1e-4)[:2] == (k + 1, 0)


def test_every_pixel_is_judged_against_its_candidates():
    """The rim pixels (the silhouette band) pass with either side's colour, and only with
    those: anything else there fails like any other pixel."""
    ev = disc()
    rim = ev.edge
    render = ev.image.copy()
    render[rim & ev.coverage] = 0.0           # the background inside the rim: a candidate
    render[rim & ~ev.coverage] = 0.5          # the disc outside it: a candidate
    m = compare.compare(render, ev, tol=1e-6)
    assert m.passed(), m.summary()
    assert m.second_candidate_pixels == int(rim.sum()) > 0
    assert m.max_abs == 0.0
    render[rim] = 0.25                         # neither: judged and failed
    m = compare.compare(render, ev, tol=1e-6)
    inside, outside = int((rim & ev.coverage).sum()), int((rim & ~ev.coverage).sum())
    assert m.counts() == (inside, outside, 0)
    assert m.rule() == "beyond_tolerance" and not m.passed()
    assert m.max_abs == m.background_max_abs == 0.25


def test_no_share_threshold_an_image_of_nothing_but_edges_passes():
    # every pixel has a second candidate (a render may show either colour), and no pixel is
    # excused: all 100 are judged, and all pass with the colour they show
    h, w = 10, 10
    image = np.zeros((h, w, 3))
    other = np.full((h * w, 3), 0.7)
    ev = FakeEvaluation(image=image, coverage=np.ones((h, w), bool),
                        edge=np.ones((h, w), bool),
                        candidates=candidates_at(np.arange(h * w), other))
    render = np.where((np.arange(h * w) % 3 == 0).reshape(h, w, 1), 0.7, 0.0) * np.ones(3)
    m = compare.compare(render, ev, 1e-4)
    assert m.passed() and m.object_pixels == 100
    assert m.second_candidate_pixels == int((np.arange(100) % 3 == 0).sum())
    render[5, 5] = 2e-4                        # one pixel matching neither: the render fails
    m = compare.compare(render, ev, 1e-4)
    assert not m.passed() and m.counts()[0] == 1
    assert m.passed(tol=1e-3)


def test_background_is_judged_separately():
    ev = disc()
    render = ev.image.copy()
    bg = np.argwhere(~ev.coverage & ~ev.edge)
    render[bg[:, 0], bg[:, 1]] = 0.25  # an object the evaluator does not know about
    m = compare.compare(render, ev, tol=1e-4)
    assert m.max_abs == 0.0
    assert m.background_max_abs == 0.25
    # the rim's outside pixels (band pixels of the background) were left alone
    assert m.background_rmse == pytest.approx(0.25 * math.sqrt(len(bg) / m.background_pixels))
    assert not m.passed() and m.rule() == "background"
    assert m.summary().startswith(f"FAIL: {len(bg)} background pixels beyond 1e-4 (worst 0.25 ")
    assert "where the scene has no object" in m.summary()


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nonfinite_render_pixels_fail_even_where_a_candidate_would_match(bad):
    ev = disc()
    render = ev.image.copy()
    ys, xs = np.nonzero(ev.edge)
    render[ys[0], xs[0], 1] = bad
    m = compare.compare(render, ev, tol=1e-4)
    assert m.nonfinite == 1 and m.first_nonfinite == (int(xs[0]), int(ys[0]))
    assert not m.passed() and m.rule() == "nonfinite"
    assert m.summary().startswith(f"FAIL: 1 pixel NaN or inf (first at x={xs[0]} y={ys[0]}")
    render = ev.image.copy()
    ys, xs = np.nonzero(ev.coverage & ~ev.edge)
    render[ys[0], xs[0], 1] = bad
    m = compare.compare(render, ev, tol=1e-4)
    assert m.nonfinite == 1 and math.isinf(m.max_abs) and m.within == m.object_pixels - 1
    json.dumps(compare.report(m), allow_nan=False)  # inf becomes null, never invalid JSON


def test_black_aovs_are_named_not_written_and_not_judged():
    """An OSL study in Cycles writes its AOV layers black (Cycles runs no shader AOV from OSL):
    verify says so instead of printing a FAIL beside the PASS. A black AOV whose term is black
    too (k_s = 0) is still judged, and one that is wrong but not black still fails."""
    ev = disc()
    black = np.zeros_like(ev.image)
    m = compare.compare(ev.image, ev, 1e-4, aovs={"ambient": black, "diffuse": black,
                                                  "specular": black})
    assert m.passed() and m.aovs == {}
    assert m.unwritten_aovs == ["ambient", "diffuse", "specular"]
    (line,) = m.aov_lines()
    assert line.startswith("AOV ambient/diffuse/specular: black in the render")
    assert "not judged" in line and "FAIL" not in line
    assert m.to_dict()["aovs_not_written"] == ["ambient", "diffuse", "specular"]
    ev.specular = np.zeros_like(ev.image)
    m = compare.compare(ev.image, ev, 1e-4, aovs={"specular": black,
                                                  "diffuse": 0.5 * ev.diffuse})
    assert m.unwritten_aovs == [] and m.aovs["specular"].passed()
    assert not m.aovs["diffuse"].passed()
    assert m.aov_lines()[1].startswith("AOV diffuse: FAIL")


def test_size_mismatch_is_a_clear_error():
    ev = disc(20, 30)
    with pytest.raises(compare.CompareError, match=r"render is 31x20 .* scene renders 30x20"):
        compare.compare(np.zeros((20, 31, 3)), ev, 1e-4)
    with pytest.raises(compare.CompareError, match=r"\(H, W, 3\)"):
        compare.compare(np.zeros((20, 30)), ev, 1e-4)


def test_aovs_are_judged_against_the_candidates_own_terms():
    ev = disc()
    rim_in = ev.edge & ev.coverage
    aovs = {"ambient": ev.ambient.copy(), "diffuse": ev.diffuse + 0.01 * ev.coverage[..., None],
            "specular": ev.specular.copy()}
    aovs["ambient"][rim_in] = 0.0     # the background candidate's ambient term
    m = compare.compare(ev.image, ev, 1e-4, aovs=aovs)
    assert set(m.aovs) == {"ambient", "diffuse", "specular"}
    assert m.aovs["ambient"].passed() and m.aovs["specular"].passed()
    assert m.aovs["ambient"].second_candidate_pixels == int(rim_in.sum())
    assert m.aovs["diffuse"].max_abs == pytest.approx(0.01)
    assert not m.aovs["diffuse"].passed()
    assert m.passed()  # the combined image decides; AOVs are diagnostics in the report
    assert m.to_dict()["aovs"]["diffuse"]["passed"] is False
    ev.specular = None  # an evaluation without a term: that AOV is skipped, not an error
    assert set(compare.compare(ev.image, ev, 1e-4, aovs=aovs).aovs) == {"ambient", "diffuse"}


def test_default_tolerances_follow_the_engine():
    assert compare.default_tolerance("cycles") == CYCLES_MAX_ABS
    assert compare.default_tolerance("eevee") == EEVEE_MAX_ABS
    assert compare.default_tolerance("evaluator") == CYCLES_MAX_ABS


def test_summary_lines_name_the_rule_and_the_place():
    ev = disc()
    m = compare.compare(ev.image, ev, 1e-4)
    n_obj, n_bg = int(ev.coverage.sum()), int((~ev.coverage).sum())
    assert m.summary() == (f"PASS: {n_obj} object and {n_bg} background pixels within 1e-4 "
                           f"(max abs 0); no pixel needed a second candidate")
    render = ev.image.copy()
    render[ev.edge & ev.coverage] = 0.0
    second = int((ev.edge & ev.coverage).sum())
    # the disc's rim candidates are kind 2: what lies behind a silhouette
    assert compare.compare(render, ev, 1e-4).summary().endswith(
        f"; {second} matched a second candidate ({second} behind a silhouette)")
    render = ev.image.copy()
    render[100, 97, 0] += 3.1e-3
    render[101, 200, 1] -= 2e-4
    m = compare.compare(render, ev, 1e-4)
    assert m.summary() == ("FAIL: 2 pixels beyond 1e-4 (worst 3.1e-3 at x=97 y=100, triangle 0 "
                           "of 'Disc')")
    render[0, 0] = 0.5
    assert m.to_dict()["rule"] == "beyond_tolerance"
    m = compare.compare(render, ev, 1e-4)
    assert m.summary() == ("FAIL: 2 pixels beyond 1e-4 (worst 3.1e-3 at x=97 y=100, triangle 0 "
                           "of 'Disc'); 1 background pixel beyond 1e-4 (worst 0.5 at x=0 y=0, "
                           "where the scene has no object)")
    assert m.rule() == "beyond_tolerance"      # the first broken rule names the verdict
    assert "\n" not in m.summary()


def test_short_numbers():
    assert [compare._sci(x) for x in (1e-4, 3.1e-3, 2e-3, 0.25, 12.0, 0.0, 1.25e-5)] == \
        ["1e-4", "3.1e-3", "2e-3", "0.25", "12", "0", "1.25e-5"]


# ---------------------------------------------------------------------------------------------
# heat-map


def luminance(rgb):
    return rgb @ np.array([0.2126, 0.7152, 0.0722])


def test_colormap_is_viridis_and_perceptually_ordered():
    np.testing.assert_allclose(compare.colormap(0.0), [0.2670, 0.0049, 0.3294])
    np.testing.assert_allclose(compare.colormap(1.0), [0.9932, 0.9062, 0.1439])
    # viridis at 0.5 is matplotlib's #21918c
    np.testing.assert_allclose(compare.colormap(0.5), np.array([0x21, 0x91, 0x8C]) / 255,
                               atol=4e-3)
    lum = luminance(compare.colormap(np.linspace(0, 1, 257)))
    assert np.all(np.diff(lum) > 0)  # brighter = larger error, monotonically


def test_error_scale_is_log_and_centred_on_the_tolerance():
    tol = 1e-4
    t = compare.error_scale(np.array([0.0, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1.0]), tol)
    np.testing.assert_allclose(t, [0, 0, 0.25, 0.5, 0.75, 1, 1], atol=1e-12)


def test_heatmap_marks_failed_second_candidate_and_nan_pixels():
    ev = disc(h=40, w=50)
    render = ev.image.copy()
    judged = np.argwhere(ev.coverage & ~ev.edge)
    y0, x0 = judged[0]
    render[y0, x0, 0] += 1e-4  # exactly the tolerance: the middle colour
    y1, x1 = judged[2]
    render[y1, x1, 1] += 5e-4  # beyond: red
    ys, xs = np.nonzero(ev.edge & ev.coverage)
    render[ys[0], xs[0]] = 0.0  # the background candidate at the rim: white
    yb, xb = np.argwhere(~ev.coverage & ~ev.edge)[0]
    render[yb, xb, 2] = np.nan
    hm = compare.heatmap(render, ev, 1e-4)
    k = max(1, min(8, 256 // 40))  # small images are enlarged
    assert hm.dtype == np.uint8
    assert hm.shape[0] >= 40 * k and hm.shape[1] > 50 * k  # room for the legend
    px = lambda y, x: hm[y * k, x * k].tolist()  # noqa: E731
    assert px(ys[0], xs[0]) == [255, 255, 255]
    assert px(y1, x1) == [255, 0, 0]
    assert px(yb, xb) == [255, 0, 255]
    np.testing.assert_array_equal(px(y0, x0), np.round(compare.colormap(0.5) * 255))
    np.testing.assert_array_equal(px(*judged[1]), np.round(compare.colormap(0.0) * 255))
    # the legend's bar runs from the brightest colour at the top to the darkest at the bottom
    bar = hm[:, 50 * k + 8 + 8]
    column = [luminance(c.astype(float)) for c in bar]
    assert column[12] > column[hm.shape[0] // 2]
    # and the three marks have their swatches below it
    colours = {tuple(c) for c in hm[:, 50 * k + 8 + 4]}
    assert {(255, 0, 0), (255, 255, 255), (255, 0, 255)} <= colours


# ---------------------------------------------------------------------------------------------
# report


def test_report_and_report_folder(tmp_path):
    ev = disc()
    render = ev.image.copy()
    render[ev.coverage] += 1e-3
    m = compare.compare(render, ev, 1e-4)
    doc = compare.report(m, render_path="r.exr", scene_path="s.json", evaluation=ev,
                         engine="cycles")
    assert doc["passed"] is False and doc["max_abs"] == pytest.approx(1e-3)
    assert doc["share_within"] == 0.0 and doc["tolerance"] == 1e-4
    assert doc["rule"] == "beyond_tolerance" and doc["summary"].startswith("FAIL: ")
    assert doc["second_candidate_pixels"] == 0
    written = compare.write_report(tmp_path / "fail", render, ev, m, doc, reference_exr=True)
    names = sorted(p.name for p in written)
    assert names == ["diff.png", "reference.exr", "reference.png", "render.png", "report.json"]
    saved = json.loads((tmp_path / "fail" / "report.json").read_text())
    assert saved["object_pixels"] == m.object_pixels and saved["render"] == "r.exr"
    ref = imageio.read_render(tmp_path / "fail" / "reference.exr")
    np.testing.assert_array_equal(ref.rgb, ev.image.astype(np.float32))
    assert set(ref.aovs) == {"ambient", "diffuse", "specular"}

    # the float reference only when asked for (24 MB at 1920x1080, rarely opened)
    written = compare.write_report(tmp_path / "fail-pngs", render, ev, m, doc)
    assert sorted(p.name for p in written) == ["diff.png", "reference.png", "render.png",
                                               "report.json"]
    assert sorted(p.name for p in (tmp_path / "fail-pngs").iterdir()) == [
        "diff.png", "reference.png", "render.png", "report.json"]

    good = compare.compare(ev.image, ev, 1e-4)
    written = compare.write_report(tmp_path / "pass", ev.image, ev, good,
                                   compare.report(good))
    assert sorted(p.name for p in written) == ["diff.png", "report.json"]


# ---------------------------------------------------------------------------------------------
# against the real evaluator


def test_reference_exr_of_the_real_evaluator_compares_within_float32_rounding(tmp_path):
    from blender_phong.evaluate import evaluate

    ev = evaluate(study_scene())
    imageio.write_exr(tmp_path / "ref.exr", ev.image, compare.evaluation_aovs(ev))
    back = imageio.read_render(tmp_path / "ref.exr")
    m = compare.compare(back.rgb, ev, tol=CYCLES_MAX_ABS, aovs=back.aovs)
    # float32 rounding: |x − f32(x)| ≤ 2⁻²⁴ |x|
    assert m.max_abs <= 2.0 ** -24 * ev.image.max()
    assert m.passed() and all(a.passed() for a in m.aovs.values())
    assert m.object_pixels > 100


# ---------------------------------------------------------------------------------------------
# real Blender files


BLENDER_EXR = r"""
import sys
import bpy

out = sys.argv[-1]
bpy.ops.wm.read_factory_settings(use_empty=True)
sc = bpy.context.scene
sc.render.engine = "CYCLES"
sc.cycles.samples = 1
sc.cycles.use_denoising = False
sc.cycles.pixel_filter_type = "GAUSSIAN"
sc.cycles.filter_width = 0.01
sc.render.resolution_x, sc.render.resolution_y = 8, 6
world = bpy.data.worlds.new("black")
world.color = (0, 0, 0)
sc.world = world
cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
cam.data.type = "ORTHO"
cam.location = (0, 0, 5)
sc.collection.objects.link(cam)
sc.camera = cam
bpy.ops.mesh.primitive_plane_add(size=20)
mat = bpy.data.materials.new("m")
if mat.node_tree is None:
    mat.use_nodes = True
nt = mat.node_tree
nt.nodes.clear()
out_node = nt.nodes.new("ShaderNodeOutputMaterial")
emit = nt.nodes.new("ShaderNodeEmission")
emit.inputs["Color"].default_value = (0.25, 0.5, 0.75, 1)
nt.links.new(emit.outputs[0], out_node.inputs["Surface"])
vl = sc.view_layers[0]
for name, value in (("ambient", 0.125), ("diffuse", 0.375), ("specular", 0.625)):
    aov = vl.aovs.add()
    aov.name, aov.type = name, "COLOR"
    node = nt.nodes.new("ShaderNodeOutputAOV")
    node.aov_name = name
    node.inputs["Color"].default_value = (value, value, value, 1)
bpy.context.object.data.materials.append(mat)
s = sc.render.image_settings
if hasattr(s, "media_type"):  # Blender 5.x chooses multilayer through the media type
    s.media_type = "MULTI_LAYER_IMAGE"
s.file_format = "OPEN_EXR_MULTILAYER"
s.color_depth = "32"
sc.render.filepath = out
bpy.ops.render.render(write_still=True)
"""


@pytest.mark.slow
@pytest.mark.blender
def test_reads_the_multilayer_exr_blender_writes(tmp_path):
    from phong_cli.blender_runner import run_script

    script = tmp_path / "make_exr.py"
    script.write_text(BLENDER_EXR)
    proc = run_script(script, [str(tmp_path / "render.exr")], capture=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    img = imageio.read_render(tmp_path / "render.exr")
    assert img.combined == "ViewLayer.Combined" and img.size == (8, 6)
    np.testing.assert_allclose(img.rgb, np.broadcast_to([0.25, 0.5, 0.75], (6, 8, 3)),
                               atol=1e-6)
    for name, value in (("ambient", 0.125), ("diffuse", 0.375), ("specular", 0.625)):
        np.testing.assert_allclose(img.aovs[name], value, atol=1e-6)
