"""What a failing image shows instead: the handout evaluated under a catalogue of named mistakes.

Each entry of :data:`CATALOGUE` is the evaluator with one documented deviation (a
``mistakes.Slips`` flag of the shading pipeline, a changed scene, a changed sample offset, or
a term left out); :func:`image_mistakes` adds what happens to the image file (rows flipped, the
sRGB curve twice or not at all, truncation). :func:`diagnose` judges the student's image
against every one with the verdict's own machinery (``compare.judge``: each pixel against its
candidates, in the image's space, at the same tolerance) and names the one it matches, or the
one that comes closest and on how much of the object; combinations (a model mistake with a
flipped or mis-encoded image) are tried when no single one matches.

Cost: the catalogue shares the correct evaluation's raster. Every model mistake re-shades the
same hits (the nearest hit of each pixel and its candidate triangles, found once with
``raster.hits_at``); only the half-pixel shift samples the scene again. Each mistake's image is
computed once per handout and kept in ``handout.cache``, so a class pays for it once.
"""

from __future__ import annotations

import copy
import threading
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from . import compare, lighting, raster, shading
from .evaluate import BAND, BEHIND, DEPTH
from .imageio import srgb_encode
from .mistakes import NONE, Slips
from .scene import Light
from .submission import encoder, evaluation_of


@dataclass(frozen=True)
class Mistake:
    """One named mistake of the shading (a variant of the evaluation).

    name : id (CLI, reports); title : what the student did, in words
    slips : the shading pipeline's deviation; scene : a function Scene → changed copy, or None
    offset : the sample offset inside a pixel (window units; (0.5, 0.5) the centre)
    drop : a term left out ("ambient", "diffuse", "specular") or None
    applies : whether the mistake can be made in a scene (e.g. a mode the scene uses)
    """

    name: str
    title: str
    slips: Slips = NONE
    scene: Callable | None = None
    offset: tuple = (0.5, 0.5)
    drop: str | None = None
    applies: Callable | None = None


def _materials(scene, change):
    out = copy.copy(scene)
    out.materials = [change(m) for m in scene.materials]
    return out


def _swap_model(scene):
    return _materials(scene, lambda m: replace(
        m, specular_model="blinn" if m.specular_model == "phong" else "phong"))


def _mode(asked, given):
    def change(scene):
        return _materials(scene, lambda m: replace(m, shading=given) if m.shading == asked
                          else m)
    return change


def _every(mode):
    def change(scene):
        return _materials(scene, lambda m: replace(m, shading=mode))
    return change


def _flat_centroid(scene):
    return _materials(scene, lambda m: replace(m, flat_at="centroid"))


def _lights_in_camera(scene):
    """The lights' coordinates taken as camera coordinates: world = C · given."""
    C = scene.camera.matrix_world.copy()
    C[:3, :3] /= np.linalg.norm(C[:3, :3], axis=0)
    out = copy.copy(scene)
    out.lights = [Light(matrix_world=C @ light.matrix_world, type=light.type, name=light.name,
                        color=light.color, intensity=light.intensity)
                  for light in scene.lights]
    return out


def _uses(mode):
    return lambda scene: any(m.shading == mode for m in scene.materials)


def _flat_at(where):
    return lambda scene: any(m.shading == "flat" and m.flat_at == where
                             for m in scene.materials)


def _model(model):
    return lambda scene: any(m.specular_model == model for m in scene.materials)


def _modes_used(scene):
    return len({m.shading for m in scene.materials}) > 1


_MODE_WORDS = {"flat": "flat", "gouraud": "Gouraud", "phong": "Phong (per-pixel)"}

#: The model mistakes, in the order a diagnosis prefers them when several match.
CATALOGUE = (
    Mistake("normals-by-M", "normals transformed by M instead of (M⁻¹)ᵀ",
            Slips(normals_by_model=True)),
    Mistake("not-renormalised", "interpolated normals not renormalised",
            Slips(unnormalised=True), applies=_uses("phong")),
    Mistake("blinn-for-phong", "Blinn's (n·h)^p instead of Phong's (R·e)^p",
            scene=_swap_model, applies=_model("phong")),
    Mistake("phong-for-blinn", "Phong's (R·e)^p instead of Blinn's (n·h)^p",
            scene=_swap_model, applies=_model("blinn")),
    Mistake("unclamped-diffuse", "no max(0, ·) on n·L (negative diffuse on the dark side)",
            Slips(unclamped_diffuse=True)),
    Mistake("unclamped-specular", "no max(0, ·) on R·e before the power",
            Slips(unclamped_specular=True)),
    Mistake("specular-unlit", "specular also where n·L ≤ 0", Slips(specular_unlit=True)),
    Mistake("constant-eye", "e the camera's axis instead of from the point to the camera",
            Slips(constant_eye=True)),
    Mistake("lights-in-camera-space", "the lights' coordinates used as camera coordinates",
            scene=_lights_in_camera),
    Mistake("ambient-once", "ambient k_a once instead of once per light",
            Slips(ambient_once=True)),
    Mistake("no-ambient", "the ambient term left out", drop="ambient"),
    Mistake("no-diffuse", "the diffuse term left out", drop="diffuse"),
    Mistake("no-specular", "the specular term left out", drop="specular"),
    Mistake("integer-centres", "pixels sampled at integer coordinates (no + 0.5)",
            offset=(0.0, 0.0)),
    Mistake("flat-first-vertex", "flat shading at the first vertex instead of the centroid",
            Slips(flat_first_corner=True), applies=_flat_at("centroid")),
    Mistake("flat-centroid", "flat shading at the centroid instead of the first vertex",
            scene=_flat_centroid, applies=_flat_at("provoking")),
    *(Mistake(f"{given}-for-{asked}", f"{_MODE_WORDS[given]} shading where "
              f"{_MODE_WORDS[asked]} was asked", scene=_mode(asked, given),
              applies=_uses(asked))
      for asked in ("flat", "gouraud", "phong") for given in ("flat", "gouraud", "phong")
      if asked != given),
    *(Mistake(f"all-{mode}", f"every object {_MODE_WORDS[mode]}, whatever was asked",
              scene=_every(mode), applies=_modes_used)
      for mode in ("flat", "gouraud", "phong")),
)

BY_NAME = {m.name: m for m in CATALOGUE}


@dataclass(frozen=True)
class ImageMistake:
    """A mistake in writing the image: ``encode`` maps linear values to what the file then holds
    (None: the file's own encoding), ``flip`` the rows are upside down."""

    name: str
    title: str
    encode: Callable | None = None
    flip: bool = False


def _clip(x):
    return np.clip(np.nan_to_num(np.asarray(x, np.float64), nan=0.0), 0.0, 1.0)


def image_mistakes(space):
    """The file-writing mistakes possible for an image in ``space``."""
    out = [ImageMistake("flipped", "the image flipped vertically (rows bottom first)",
                        flip=True)]
    levels = 255 if "8bit" in space else 65535
    if space.startswith("srgb"):
        out += [ImageMistake("no-srgb", "linear values written where sRGB was declared (no "
                             "sRGB curve)", _clip),
                ImageMistake("srgb-twice", "the sRGB curve applied twice",
                             lambda x: srgb_encode(srgb_encode(x)))]
    else:
        out += [ImageMistake("srgb-applied", "sRGB-encoded values in a linear file",
                             srgb_encode)]
    if space != "linear-float":
        base = srgb_encode if space.startswith("srgb") else _clip
        # floor(v) is the rounding of v − ½ step: judged like rounding, at the same tolerance
        out.append(ImageMistake("truncated", "8-bit values truncated instead of rounded",
                                lambda x: base(x) - 0.5 / levels))
    return out


# ---------------------------------------------------------------------------------------------
# the mistakes' images


@dataclass
class Expected:
    """A mistake's image in linear values: ``image`` (H, W, 3) and its candidates (``pixel``
    (k,) flat indices with colours ``values`` (k, 3)); ``coverage`` (H, W)."""

    image: np.ndarray
    pixel: np.ndarray
    values: np.ndarray
    coverage: np.ndarray


def _shared(handout, ev):
    """The hits every model mistake re-shades: the nearest hit of each covered pixel and the
    triangle candidates (edge band, behind, depth), with their barycentrics and points."""
    got = handout.cache.get("diagnosis-hits")
    if got is not None:
        return got
    scene, geom, _ = ev.context
    tri_img = ev.triangle.reshape(-1)
    pix = np.flatnonzero(tri_img >= 0)
    cand = ev.candidates
    sel = (cand.triangle >= 0) & np.isin(cand.kind, (BAND, BEHIND, DEPTH))
    all_pix = np.concatenate([pix, cand.pixel[sel]])
    all_tri = np.concatenate([tri_img[pix], cand.triangle[sel]])
    if len(all_tri):
        bary, pos = raster.hits_at(scene.camera, geom.soup, all_tri, all_pix, (0.5, 0.5))
    else:
        bary, pos = np.zeros((0, 3)), np.zeros((0, 3))
    bg = (cand.triangle < 0)
    got = handout.cache["diagnosis-hits"] = (pix, all_pix, all_tri, bary, pos,
                                             cand.pixel[bg], cand.image[bg])
    return got


def _total(terms, drop):
    parts = [getattr(terms, n) for n in ("ambient", "diffuse", "specular") if n != drop]
    return parts[0] + parts[1] + (parts[2] if len(parts) > 2 else 0.0)


def expected(handout, mistake):
    """The handout's image under ``mistake`` (a :class:`Mistake`), cached per handout."""
    cache = handout.cache.setdefault("diagnosis", {})
    if mistake.name in cache:
        return cache[mistake.name]
    # submissions graded on several threads share the handout: each image is made once
    with handout.cache.setdefault("diagnosis-lock", threading.RLock()):
        if mistake.name not in cache:
            cache[mistake.name] = _expected(handout, mistake)
    return cache[mistake.name]


def _expected(handout, mistake):
    ev = evaluation_of(handout)
    scene, geom, lights = ev.context
    h, w = ev.image.shape[:2]
    if mistake.scene is not None:
        scene = mistake.scene(scene)
        lights = lighting.pack_lights(scene.lights)
    if mistake.slips.normals_by_model:
        geom = shading.prepare(scene, mistake.slips)
    if mistake.offset != (0.5, 0.5):
        from .passes import sample_pass

        one = sample_pass(scene, geom, lights, mistake.offset)
        out = Expected(one.total.reshape(h, w, 3), one.candidates.pixel,
                       one.candidates.image, one.coverage)
    else:
        pix, all_pix, all_tri, bary, pos, bg_pix, bg_val = _shared(handout, ev)
        got = shading.shade_hits(scene, geom, all_tri, bary, pos, lights, variants=True,
                                 slips=mistake.slips or None)
        total = _total(got.terms, mistake.drop)
        image = np.empty((h * w, 3))
        image[:] = scene.render.background
        image[pix] = total[:len(pix)]
        variants = _total(got.variants, mistake.drop) if len(got.variant_of) else \
            np.zeros((0, 3))
        pixel = np.concatenate([all_pix[len(pix):], all_pix[got.variant_of], bg_pix])
        values = np.concatenate([total[len(pix):], variants, bg_val])
        out = Expected(image.reshape(h, w, 3), pixel, values, ev.coverage)
    return out


# ---------------------------------------------------------------------------------------------
# diagnosing


@dataclass
class Diagnosis:
    """What a failing image matches instead (:func:`diagnosis.diagnose`).

    name : the mistake's id (``diagnosis.CATALOGUE``; "flipped+blinn" for a combination)
    title : its words; matches : every pixel within tolerance of the mistake's image
    share : share of the object pixels within tolerance of it (0..1); line : one sentence
    also : other mistakes that match as well (the same image)
    """

    name: str
    title: str
    matches: bool
    share: float
    line: str
    also: tuple = ()

    def to_dict(self):
        return {"name": self.name, "title": self.title, "matches": self.matches,
                "share": self.share, "line": self.line, "also": list(self.also)}


@dataclass
class Trial:
    """One hypothesis judged: its name, title, share of object pixels within tolerance, and
    whether every pixel is."""

    name: str
    title: str
    share: float
    matches: bool


def _judge(sub_rgb, shown, tol, coverage):
    """(share of the object pixels within ``tol``, every pixel within) of the student's image
    against ``shown`` = (image, candidate pixels, candidate colours) in its space."""
    image, pixel, values = shown
    j = compare.judge(sub_rgb, image, pixel, values)
    ok = np.isfinite(j.best) & (j.best <= tol)
    n = int(coverage.sum())
    share = float(ok[coverage].sum() / n) if n else 1.0
    return share, bool(ok.all())


def _shown(handout, key, exp, encode):
    """``exp`` encoded by ``encode`` (image, pixels, values), kept per handout under ``key``:
    the encoding of a class's hypotheses is done once."""
    cache = handout.cache.setdefault("diagnosis-shown", {})
    if key not in cache:
        cache[key] = (encode(exp.image), exp.pixel, encode(exp.values))
    return cache[key]


def trials(handout, sub, *, combine=True, progress=None):
    """Every hypothesis judged against ``sub`` (a submission.Submission), singles first, then (when
    no single one matches and ``combine``) a model mistake with a file mistake, and two file
    mistakes. The first is the formula itself ("none")."""
    ev = evaluation_of(handout)
    tol = sub.tolerance
    own = encoder(sub.space)
    coverage = np.asarray(ev.coverage, bool)
    rgb = np.asarray(sub.rgb, np.float64)
    flipped = rgb[::-1]
    correct = Expected(ev.image, ev.candidates.pixel, ev.candidates.image, coverage)
    scene = handout.scene
    models = [m for m in CATALOGUE if m.applies is None or m.applies(scene)]
    files = image_mistakes(sub.space)

    def run(name, title, model, exp, im=None):
        encoding = im.name if im is not None and im.encode else sub.space
        shown = _shown(handout, (model, encoding), exp,
                       im.encode if im is not None and im.encode else own)
        share, ok = _judge(flipped if im is not None and im.flip else rgb, shown, tol,
                           coverage)
        return Trial(name, title, share, ok)

    out = [run("none", "no mistake: the formula itself", "none", correct)]
    for k, m in enumerate(models):
        out.append(run(m.name, m.title, m.name, expected(handout, m)))
        if progress is not None:
            progress(k + 1, len(models))
    out += [run(im.name, im.title, "none", correct, im) for im in files]
    if combine and not any(t.matches for t in out):
        for m in models:
            exp = expected(handout, m)
            for im in files:
                out.append(run(f"{im.name}+{m.name}", f"{im.title}, and {m.title}", m.name,
                               exp, im))
        for a in files:
            for b in files:
                if a.flip and not b.flip and b.encode is not None:
                    both = ImageMistake(f"{a.name}+{b.name}", "", b.encode, True)
                    out.append(run(both.name, f"{a.title}, and {b.title}", "none", correct,
                                   both))
    return out


def diagnose(handout, sub, progress=None):
    """The :class:`Diagnosis` of a submission: the first mistake (catalogue order,
    singles before combinations) whose image the submission matches on every pixel; else the
    one that explains the most object pixels, if it explains more than the formula does; else
    "none" (no catalogued mistake comes closer than the formula itself). ``progress``:
    callable(done, total) over the catalogue."""
    tried = trials(handout, sub, progress=progress)
    formula = tried[0]
    hits = [t for t in tried[1:] if t.matches]
    if formula.matches:
        return Diagnosis("none", formula.title, True, formula.share,
                         "the image is the formula's on every pixel: no mistake")
    if hits:
        first = hits[0]
        return Diagnosis(first.name, first.title, True, first.share,
                         f"the image matches {first.title} on every pixel",
                         tuple(t.name for t in hits[1:]))
    best = max(tried[1:], key=lambda t: t.share, default=None)
    if best is None or best.share <= formula.share:
        return Diagnosis("none", "no catalogued mistake", False, formula.share,
                         f"no catalogued mistake comes closer than the formula itself "
                         f"({formula.share:.2%} of the object pixels within tolerance)")
    return Diagnosis(best.name, best.title, False, best.share,
                     f"closest: {best.title}, on {best.share:.2%} of the object pixels "
                     f"(the formula: {formula.share:.2%})")
