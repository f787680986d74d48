"""A made-up class for the class report's tests and benchmark: a handout of a demo scene and a
folder of submissions, most correct, some with catalogued mistakes, some unreadable.

The images are the evaluator's own (correct ones: its image as float EXR or 8-bit sRGB PNG)
and the catalogue's simplest mistakes made from it: in image space (rows flipped, a term left
out, sRGB twice) or by the evaluator on a changed scene (Blinn for Phong, Gouraud for Phong).
"""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np

from blender_phong import demo, imageio
from blender_phong.evaluate import evaluate
from blender_phong.handout import load_handout, write_handout

#: The mistakes handed in, in order (the other students hand in "exr" or "png", correct), and
#: what the grader's diagnosis calls each (blender_phong.diagnosis.CATALOGUE).
MISTAKES = ("flipped", "no_specular", "no_ambient", "srgb_twice", "blinn", "gouraud")
DIAGNOSIS = {"flipped": "flipped", "no_specular": "no-specular", "no_ambient": "no-ambient",
             "srgb_twice": "srgb-twice", "blinn": "blinn-for-phong", "gouraud": "all-gouraud"}


def _changed(scene, **material):
    s = copy.deepcopy(scene)
    for m in s.materials:
        for k, v in material.items():
            setattr(m, k, v)
    return s


def make_class(root, *, n=30, size=(640, 480), scene_name="modes", mistakes=MISTAKES,
               broken=True):
    """Write ``root/handout`` and ``root/submissions`` (``n`` students, ``len(mistakes)`` of them
    wrong, and with ``broken`` three bad entries more: a file that is no image, a folder with
    two images, an image of the wrong size). Returns (handout folder, submissions folder,
    {student: what})."""
    root = Path(root)
    scene = demo.build(scene_name, size)
    write_handout(scene, root / "handout", reference=False)
    handout = load_handout(root / "handout")
    ev = evaluate(handout.scene)
    image = np.asarray(ev.image, np.float32)
    cov = np.asarray(ev.coverage, bool)[..., None]
    subs = root / "submissions"
    subs.mkdir(parents=True, exist_ok=True)
    what = {}
    wrong = list(mistakes)
    for i in range(n):
        student = f"student{i + 1:02d}"
        kind = wrong.pop(0) if i % 4 == 1 and wrong else ("png" if i % 3 == 0 else "exr")
        what[student] = kind
        if kind == "exr":
            imageio.write_exr(subs / f"{student}.exr", image)
        elif kind == "png":
            # a folder with the image named render.png and a note beside it
            (subs / student).mkdir()
            (subs / student / "notes.txt").write_text("my renderer\n")
            imageio.write_png(subs / student / "render.png", image)
        elif kind == "flipped":
            imageio.write_exr(subs / f"{student}.exr", image[::-1].copy())
        elif kind == "no_specular":
            imageio.write_exr(subs / f"{student}.exr",
                              np.where(cov, image - ev.specular, image).astype(np.float32))
        elif kind == "no_ambient":
            imageio.write_exr(subs / f"{student}.exr",
                              np.where(cov, image - ev.ambient, image).astype(np.float32))
        elif kind == "srgb_twice":
            twice = imageio.srgb_encode(imageio.srgb_encode(image))
            imageio.write_png(subs / f"{student}.png",
                              np.round(twice * 255).astype(np.uint8))
        elif kind == "blinn":
            other = evaluate(_changed(handout.scene, specular_model="blinn")).image
            imageio.write_exr(subs / f"{student}.exr", np.asarray(other, np.float32))
        elif kind == "gouraud":
            other = evaluate(_changed(handout.scene, shading="gouraud")).image
            imageio.write_exr(subs / f"{student}.exr", np.asarray(other, np.float32))
        else:
            raise ValueError(f"unknown submission kind {kind!r}")
    if broken:
        (subs / "zoe.png").write_bytes(b"this is not a PNG file\n")
        what["zoe"] = "unreadable"
        (subs / "yann").mkdir()
        imageio.write_exr(subs / "yann" / "a.exr", image)
        imageio.write_exr(subs / "yann" / "b.exr", image)
        what["yann"] = "two images"
        imageio.write_exr(subs / "xavier.exr", image[: size[1] // 2, : size[0] // 2].copy())
        what["xavier"] = "wrong size"
        (subs / "README.txt").write_text("submissions of the class\n")
    return root / "handout", subs, what
