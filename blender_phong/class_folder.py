"""A class's submissions folder: which image is whose.

SUBMISSIONS/ holds one entry per student:

- an image file (``alice.png``): the student is its name without the suffix;
- a folder (``bob/``): the student is the folder's name, the image the one image file anywhere
  inside it (hidden files and folders skipped); when it holds several, the one named
  ``render.*`` (a file ``encoding.txt`` beside it may say ``srgb`` or ``linear`` for an 8-bit
  image). A folder with no image, or with several and none called ``render``, is a submission
  with its reason, graded as unreadable.

Other files at the top (a README, a zip) are listed as ignored, never graded. Names starting
with ``.`` or ``_`` are skipped (``.DS_Store``, ``__MACOSX``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

#: Image files a submission may be (the grader reads these: docs/grading.md).
IMAGE_SUFFIXES = (".png", ".exr", ".pfm", ".ppm", ".pnm", ".pgm", ".tif", ".tiff", ".hdr")

#: At most this many files are looked at inside one student's folder: a folder of a whole
#: project checkout is refused by name instead of walked without end.
MAX_FILES_PER_FOLDER = 10_000

#: At most this many entries in a submissions folder (a class, not a file system: each is a row
#: of the page and a few hundred kB of report); more is refused by name.
MAX_SUBMISSIONS = 5_000

#: The encodings an ``encoding.txt`` may declare for an 8-bit image.
ENCODINGS = ("srgb", "linear")


@dataclass
class Submission:
    """One student's entry: ``image`` the file to grade, or None with ``problem`` saying why."""

    student: str
    source: Path
    image: Path | None
    problem: str | None = None
    encoding: str | None = None

    @property
    def slug(self):
        """A file-name-safe, unique-enough id for the report's files."""
        return re.sub(r"[^A-Za-z0-9._-]+", "_", self.student).strip("._") or "student"


def _hidden(path):
    return path.name.startswith((".", "_"))


def is_image(path):
    return path.is_file() and path.suffix.lower() in IMAGE_SUFFIXES


def _images_in(folder):
    found, seen = [], 0
    stack = [folder]
    while stack:
        here = stack.pop()
        for p in sorted(here.iterdir()):
            seen += 1
            if seen > MAX_FILES_PER_FOLDER:
                raise OSError(f"more than {MAX_FILES_PER_FOLDER} files: not a submission")
            if _hidden(p):
                continue
            if p.is_dir() and not p.is_symlink():
                stack.append(p)
            elif is_image(p):
                found.append(p)
    return sorted(found)


def _encoding_of(folder, image):
    for place in (image.parent, folder):
        f = place / "encoding.txt"
        if f.is_file():
            try:
                word = f.read_text(encoding="utf-8", errors="replace")[:100].strip().lower()
            except OSError:
                return None
            return word if word in ENCODINGS else None
    return None


def _from_folder(folder):
    student = folder.name
    try:
        images = _images_in(folder)
    except OSError as exc:
        return Submission(student, folder, None, f"{folder.name}/: cannot be read ({exc})")
    if not images:
        return Submission(student, folder, None,
                          f"{folder.name}/ holds no image file (expected one of "
                          f"{', '.join(s[1:] for s in IMAGE_SUFFIXES[:5])})")
    if len(images) > 1:
        named = [p for p in images if p.stem.lower() == "render"]
        if len(named) != 1:
            shown = ", ".join(str(p.relative_to(folder)) for p in images[:4])
            more = f" and {len(images) - 4} more" if len(images) > 4 else ""
            return Submission(student, folder, None,
                              f"{folder.name}/ holds {len(images)} images ({shown}{more}): keep "
                              f"one, or name the one to grade render.*")
        images = named
    return Submission(student, folder, images[0], encoding=_encoding_of(folder, images[0]))


def find(folder):
    """(submissions sorted by student, ignored top-level files) of the folder ``folder``.
    Raises OSError when the folder cannot be listed."""
    folder = Path(folder)
    subs, ignored = [], []
    entries = []
    for p in folder.iterdir():
        entries.append(p)
        if len(entries) > MAX_SUBMISSIONS:
            raise OSError(f"{folder}: more than {MAX_SUBMISSIONS} entries: not a folder of "
                          f"one class's submissions")
    for p in sorted(entries):
        if _hidden(p):
            continue
        if p.is_dir():
            subs.append(_from_folder(p))
        elif is_image(p):
            subs.append(Submission(p.stem, p, p))
        else:
            ignored.append(p.name)
    # two files of one student (alice.png, alice.exr) keep their suffixes to tell them apart
    stems = [s.student for s in subs]
    for s in subs:
        if stems.count(s.student) > 1 and s.source.is_file():
            s.student = s.source.name
    return sorted(subs, key=lambda s: s.student.lower()), ignored
