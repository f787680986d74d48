"""The scene handout's format: its name and version, the limits of its files, and what reading
one gives (:class:`Handout`); ``docs/handout-format.md``. Writing: ``handout_write``; reading:
``handout_read``; both through ``handout``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from .scene import Scene, SceneError

FORMAT = "phong-study-handout"
VERSION = 1

#: The instructor's folder beside the handout folder DIR: DIR.parent / (DIR.name + SUFFIX).
INSTRUCTOR_SUFFIX = "-instructor"

#: A matrix read back from a handout must equal the one its parameters rebuild to this relative
#: precision (JSON keeps float64 exactly; the rebuild costs a few ulps).
MATRIX_AGREEMENT = 1e-9

FLAT_POINTS = ("centroid", "first_vertex")

#: A handout's scene.json holds matrices and materials, a few kB; the meshes are OBJ files.
MAX_JSON_BYTES = 16 * 2**20

#: Bytes of memory one byte of OBJ text may cost while it is parsed (Python lists of floats
#: and ints, then the arrays): measured 7.0 on a 65k-triangle sphere (17 MB of OBJ text).
OBJ_BYTES_FACTOR = 20
SPECULAR_MODELS = ("phong", "blinn")


class HandoutError(SceneError):
    """A scene cannot be handed out, or a handout file is invalid; the message says why."""


@dataclass
class Handout:
    """A handout read by :func:`load_handout`.

    scene : the evaluator's Scene (one material per handout object, in the handout's order)
    path : the handout's scene.json; folder : its folder
    doc : the parsed scene.json
    width, height : the image size; specular : "phong" or "blinn"
    object_names : the handout objects' names, in order (scene.objects has the same)
    """

    scene: Scene
    path: Path
    doc: dict
    width: int
    height: int
    specular: str
    object_names: tuple
    cache: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def folder(self):
        return self.path.parent

    @property
    def instructor_folder(self):
        """Where :func:`write_handout` put the references (it may not exist)."""
        return instructor_folder(self.folder)


def instructor_folder(out_dir):
    out_dir = Path(out_dir)
    return out_dir.parent / (out_dir.absolute().name + INSTRUCTOR_SUFFIX)
