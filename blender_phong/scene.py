"""The study scene: camera, lights, materials and meshes, validated on construction.

Serialised as one JSON document plus one NPZ of arrays; every field is described, with units, in
``docs/scene-format.md``. Validation raises :class:`SceneError` naming the field and what was
expected, so a bad file gives one clear message rather than a NaN image (the validators:
``scene_checks``; reading the files safely: ``scene_files``).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import SCHEMA_VERSION, limits, material_defaults, variants
from .scene_checks import (
    SceneError,
    _choice,
    _fields,
    _floats,
    _integer,
    _mat_list,
    _matrix,
    _named_fields,
    _number,
    _rgb,
    _string,
    _vec_list,
    _world_bound,
)
from .scene_files import (
    MAX_JSON_BYTES,
    MESH_ARRAYS,
    _arrays_path,
    _DuplicateKey,
    _load_npz,
    _unique_keys,
)

SCHEMA_NAME = "phong-study-scene"

CAMERA_TYPES = ("PERSP", "ORTHO")
SENSOR_FITS = ("AUTO", "HORIZONTAL", "VERTICAL")
LIGHT_TYPES = ("POINT", "SUN", "SPOT")
SHADING_MODES = variants.MODE_NAMES
SPECULAR_MODELS = variants.SPECULAR_MODEL_NAMES
FLAT_AT = ("centroid", "provoking")
#: Which engine rendered the scene (its tolerance); "evaluator" for scenes made without Blender.
ENGINES = variants.ENGINE_NAMES + ("evaluator",)


# ---------------------------------------------------------------------------------------------


@dataclass
class Camera:
    """Blender's camera parameters plus its world matrix C (camera → world)."""

    matrix_world: np.ndarray
    type: str = "PERSP"
    lens: float = 50.0
    sensor_width: float = 36.0
    sensor_height: float = 24.0
    sensor_fit: str = "AUTO"
    shift_x: float = 0.0
    shift_y: float = 0.0
    ortho_scale: float = 6.0
    clip_start: float = 0.1
    clip_end: float = 100.0
    resolution_x: int = 1920
    resolution_y: int = 1080
    resolution_percentage: int = 100
    pixel_aspect_x: float = 1.0
    pixel_aspect_y: float = 1.0
    #: Blender's render border (``use_border``) in pixels of the full image, (x0, y0, x1, y1)
    #: with x0 <= x < x1 from the left and y0 <= y < y1 from the bottom, or None
    border: tuple | None = None
    #: with a border: the image is the border's pixels alone (``use_crop_to_border``); without
    #: crop it is the full image, 0 outside the border
    crop_to_border: bool = False

    def __post_init__(self):
        p = "camera"
        self.matrix_world = _matrix(self.matrix_world, f"{p}.matrix_world")
        self.type = _choice(self.type, f"{p}.type", CAMERA_TYPES)
        # Lens, sensor, shift and ortho scale within the range Blender stores (float32); the clip
        # distances within the world's (they scale with the scene)
        top = limits.FLOAT32_MAX
        self.lens = _number(self.lens, f"{p}.lens", minimum=0, strict_min=True, maximum=top)
        self.sensor_width = _number(self.sensor_width, f"{p}.sensor_width", minimum=0,
                                    strict_min=True, maximum=top)
        self.sensor_height = _number(self.sensor_height, f"{p}.sensor_height", minimum=0,
                                     strict_min=True, maximum=top)
        self.sensor_fit = _choice(self.sensor_fit, f"{p}.sensor_fit", SENSOR_FITS)
        self.shift_x = _number(self.shift_x, f"{p}.shift_x", minimum=-top, maximum=top)
        self.shift_y = _number(self.shift_y, f"{p}.shift_y", minimum=-top, maximum=top)
        self.ortho_scale = _number(self.ortho_scale, f"{p}.ortho_scale", minimum=0,
                                   strict_min=True, maximum=top)
        self.clip_start = _number(self.clip_start, f"{p}.clip_start", minimum=0,
                                  strict_min=True, maximum=limits.MAX_COORDINATE)
        self.clip_end = _number(self.clip_end, f"{p}.clip_end", minimum=0, strict_min=True,
                                maximum=limits.MAX_COORDINATE)
        if self.clip_end <= self.clip_start:
            raise SceneError(f"{p}.clip_end: expected > clip_start ({self.clip_start}), "
                             f"got {self.clip_end}")
        self.resolution_x = _integer(self.resolution_x, f"{p}.resolution_x", minimum=1,
                                     maximum=limits.MAX_SIDE)
        self.resolution_y = _integer(self.resolution_y, f"{p}.resolution_y", minimum=1,
                                     maximum=limits.MAX_SIDE)
        self.resolution_percentage = _integer(self.resolution_percentage,
                                              f"{p}.resolution_percentage", minimum=1,
                                              maximum=10000)
        self.pixel_aspect_x = _number(self.pixel_aspect_x, f"{p}.pixel_aspect_x", minimum=0,
                                      strict_min=True, maximum=limits.MAX_PIXEL_ASPECT)
        self.pixel_aspect_y = _number(self.pixel_aspect_y, f"{p}.pixel_aspect_y", minimum=0,
                                      strict_min=True, maximum=limits.MAX_PIXEL_ASPECT)
        w = self.resolution_x * self.resolution_percentage // 100
        h = self.resolution_y * self.resolution_percentage // 100
        if w < 1 or h < 1:
            raise SceneError(f"{p}.resolution_percentage: {self.resolution_percentage}% of "
                             f"{self.resolution_x}x{self.resolution_y} leaves a zero-area image")
        if max(w, h) > limits.MAX_SIDE:
            raise SceneError(f"{p}.resolution_percentage: {self.resolution_percentage}% of "
                             f"{self.resolution_x}x{self.resolution_y} is {w}x{h}, more than "
                             f"{limits.MAX_SIDE} pixels a side (Blender's largest render)")
        self._check_border(w, h)
        _world_bound(f"{p}.matrix_world (position)", self.matrix_world[:3, 3])
        if (msg := limits.projection_refusal(self)) is not None:
            raise SceneError(f"{p}: {msg}")

    def _check_border(self, w, h):
        if not isinstance(self.crop_to_border, (bool, np.bool_)):
            raise SceneError(f"camera.crop_to_border: expected true or false, got "
                             f"{self.crop_to_border!r}")
        self.crop_to_border = bool(self.crop_to_border)
        if self.border is None:
            return
        if not isinstance(self.border, (list, tuple)) or len(self.border) != 4:
            raise SceneError(f"camera.border: expected [x0, y0, x1, y1] in pixels or null, got "
                             f"{self.border!r}")
        x0, y0, x1, y1 = (_integer(v, f"camera.border[{i}]", minimum=0)
                          for i, v in enumerate(self.border))
        if not (x0 < x1 <= w and y0 < y1 <= h):
            raise SceneError(f"camera.border: expected 0 <= x0 < x1 <= {w} and 0 <= y0 < y1 <= "
                             f"{h} (the image's pixels), got {[x0, y0, x1, y1]}")
        self.border = (x0, y0, x1, y1)

    @property
    def size(self):
        """(width, height) of the rendered image in pixels: the border's with crop."""
        if self.border is not None and self.crop_to_border:
            x0, y0, x1, y1 = self.border
            return (x1 - x0, y1 - y0)
        pct = self.resolution_percentage
        return (self.resolution_x * pct // 100, self.resolution_y * pct // 100)

    @property
    def position(self):
        """Camera position in world space, (3,) float64."""
        return self.matrix_world[:3, 3].copy()

    @property
    def view_axis(self):
        """Unit vector from the scene towards the camera along its view axis (camera +Z)."""
        z = self.matrix_world[:3, 2]
        return z / np.linalg.norm(z)

    _KEYS = ("type", "lens", "sensor_width", "sensor_height", "sensor_fit", "shift_x", "shift_y",
             "ortho_scale", "clip_start", "clip_end", "resolution_x", "resolution_y",
             "resolution_percentage", "pixel_aspect_x", "pixel_aspect_y")

    def to_dict(self):
        d = {k: getattr(self, k) for k in self._KEYS}
        d["matrix_world"] = _mat_list(self.matrix_world)
        if self.border is not None:  # files without a border stay as they were
            d["border"] = [int(v) for v in self.border]
            d["crop_to_border"] = self.crop_to_border
        return d

    @classmethod
    def from_dict(cls, d):
        _fields(d, "camera", ("matrix_world",) + cls._KEYS, ("border", "crop_to_border"))
        return cls(**d)


@dataclass
class Light:
    """A point, sun or spot light: colour c_l × intensity, optional attenuation."""

    matrix_world: np.ndarray
    type: str = "POINT"
    name: str = "Light"
    color: np.ndarray = field(default_factory=lambda: np.ones(3))
    intensity: float = 1.0
    attenuation: np.ndarray | None = None
    spot_size: float = math.radians(45.0)
    spot_blend: float = 0.15

    def __post_init__(self):
        p = f"lights[{self.name!r}]"
        self.name = _string(self.name, f"{p}.name")
        self.type = _choice(self.type, f"{p}.type", LIGHT_TYPES)
        self.matrix_world = _matrix(self.matrix_world, f"{p}.matrix_world")
        self.color = _rgb(self.color, f"{p}.color")
        self.intensity = _number(self.intensity, f"{p}.intensity", minimum=0)
        _world_bound(f"{p}.matrix_world (position)", self.matrix_world[:3, 3])
        if self.attenuation is not None:
            att = _floats(self.attenuation, f"{p}.attenuation", 3, "[k_c, k_l, k_q]")
            if self.type == "SUN":
                raise SceneError(f"{p}.attenuation: a SUN light has no distance; use null")
            if att[0] <= 0:
                raise SceneError(f"{p}.attenuation: expected k_c > 0 (the factor at the light "
                                 f"itself is 1/k_c), got {att.tolist()}")
            self.attenuation = att
        self.spot_size = _number(self.spot_size, f"{p}.spot_size", minimum=0, strict_min=True,
                                 maximum=math.pi)
        self.spot_blend = _number(self.spot_blend, f"{p}.spot_blend", minimum=0, maximum=1)

    @property
    def radiance(self):
        """c_l: colour × intensity, (3,) float64."""
        return self.color * self.intensity

    @property
    def position(self):
        return self.matrix_world[:3, 3].copy()

    @property
    def direction(self):
        """Unit vector towards a SUN (or along a spot's axis, reversed): the world +Z axis."""
        z = self.matrix_world[:3, 2]
        return z / np.linalg.norm(z)

    def to_dict(self):
        d = {"name": self.name, "type": self.type, "color": _vec_list(self.color),
             "intensity": self.intensity, "matrix_world": _mat_list(self.matrix_world),
             "attenuation": None if self.attenuation is None else _vec_list(self.attenuation)}
        if self.type == "SPOT":
            d["spot_size"] = self.spot_size
            d["spot_blend"] = self.spot_blend
        return d

    @classmethod
    def from_dict(cls, d, i=0):
        return cls(**_named_fields(d, "lights", i, ("type", "color", "intensity",
                                                    "matrix_world"),
                                   ("attenuation", "spot_size", "spot_blend")))


@dataclass
class Material:
    """k_a, k_d, k_s (linear RGB), exponent p, specular model and shading mode."""

    name: str = "Material"
    ambient: np.ndarray = field(default_factory=lambda: np.array(material_defaults.AMBIENT))
    diffuse: np.ndarray = field(default_factory=lambda: np.array(material_defaults.DIFFUSE))
    specular: np.ndarray = field(default_factory=lambda: np.array(material_defaults.SPECULAR))
    exponent: float = material_defaults.EXPONENT
    specular_model: str = material_defaults.SPECULAR_MODEL
    shading: str = "phong"
    flat_at: str = "centroid"

    def __post_init__(self):
        p = f"materials[{self.name!r}]"
        self.name = _string(self.name, f"{p}.name")
        self.ambient = _rgb(self.ambient, f"{p}.ambient")
        self.diffuse = _rgb(self.diffuse, f"{p}.diffuse")
        self.specular = _rgb(self.specular, f"{p}.specular")
        self.exponent = _number(self.exponent, f"{p}.exponent", minimum=0)
        self.specular_model = _choice(self.specular_model, f"{p}.specular_model",
                                      SPECULAR_MODELS)
        self.shading = _choice(self.shading, f"{p}.shading", SHADING_MODES)
        self.flat_at = _choice(self.flat_at, f"{p}.flat_at", FLAT_AT)

    def to_dict(self):
        return {"name": self.name, "ambient": _vec_list(self.ambient),
                "diffuse": _vec_list(self.diffuse), "specular": _vec_list(self.specular),
                "exponent": self.exponent, "specular_model": self.specular_model,
                "shading": self.shading, "flat_at": self.flat_at}

    @classmethod
    def from_dict(cls, d, i=0):
        return cls(**_named_fields(d, "materials", i, ("ambient", "diffuse", "specular",
                                                       "exponent"),
                                   ("specular_model", "shading", "flat_at")))


@dataclass
class MeshObject:
    """A triangulated mesh in object space with its model matrix M.

    positions : (n, 3) float64, object space
    triangles : (m, 3) int64 vertex indices, Blender's loop-triangle order
    corner_normals : (m, 3, 3) float64, object-space normal at each triangle corner
    material_index : (m,) int64 into ``materials`` (the object's slots → scene material indices)
    """

    name: str
    matrix_world: np.ndarray
    positions: np.ndarray
    triangles: np.ndarray
    corner_normals: np.ndarray
    material_index: np.ndarray | None = None
    materials: list = field(default_factory=lambda: [0])

    def __post_init__(self):
        p = f"objects[{self.name!r}]"
        self.name = _string(self.name, f"{p}.name")
        self.matrix_world = _matrix(self.matrix_world, f"{p}.matrix_world")
        self.positions = _array(self.positions, f"{p}.positions", np.float64, (None, 3))
        self.triangles = _array(self.triangles, f"{p}.triangles", np.int64, (None, 3))
        m = len(self.triangles)
        self.corner_normals = _array(self.corner_normals, f"{p}.corner_normals", np.float64,
                                     (m, 3, 3))
        if self.material_index is None:
            self.material_index = np.zeros(m, dtype=np.int64)
        self.material_index = _array(self.material_index, f"{p}.material_index", np.int64, (m,))
        n = len(self.positions)
        if m and (self.triangles.min() < 0 or self.triangles.max() >= n):
            raise SceneError(f"{p}.triangles: vertex indices must be in [0, {n}), got "
                             f"[{self.triangles.min()}, {self.triangles.max()}]")
        with np.errstate(over="ignore", invalid="ignore"):
            world = self.positions @ self.matrix_world[:3, :3].T + self.matrix_world[:3, 3]
        _world_bound(f"{p}.positions (after matrix_world)", world)
        if not isinstance(self.materials, (list, tuple)) or not self.materials:
            raise SceneError(f"{p}.materials: expected a non-empty list of material indices")
        self.materials = [_integer(k, f"{p}.materials[{i}]", minimum=0)
                          for i, k in enumerate(self.materials)]
        if m and (self.material_index.min() < 0
                  or self.material_index.max() >= len(self.materials)):
            raise SceneError(f"{p}.material_index: expected values in [0, {len(self.materials)}) "
                             f"(the object's material slots), got [{self.material_index.min()}, "
                             f"{self.material_index.max()}]")

    @property
    def triangle_materials(self):
        """(m,) int64: the scene material index of every triangle."""
        return np.asarray(self.materials, dtype=np.int64)[self.material_index]


def _array(value, name, dtype, shape):
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):
        raise SceneError(f"{name}: expected a numeric array") from None
    if arr.dtype == object or not np.issubdtype(arr.dtype, np.number) or arr.dtype.kind == "c":
        raise SceneError(f"{name}: expected an array of real numbers, got dtype {arr.dtype}")
    if np.issubdtype(dtype, np.integer) and not np.issubdtype(arr.dtype, np.integer):
        raise SceneError(f"{name}: expected integers, got dtype {arr.dtype}")
    arr = arr.astype(dtype, copy=False)
    if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
        want = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
        raise SceneError(f"{name}: expected shape {want}, got {arr.shape}")
    if np.issubdtype(dtype, np.floating) and not np.all(np.isfinite(arr)):
        raise SceneError(f"{name}: expected finite values (found NaN or inf)")
    return arr


@dataclass
class RenderInfo:
    engine: str = "evaluator"
    aa_samples: int = 1
    background: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self):
        self.engine = _choice(self.engine, "render.engine", ENGINES)
        self.aa_samples = _integer(self.aa_samples, "render.aa_samples", minimum=1)
        if (msg := limits.samples_refusal("render.aa_samples", self.aa_samples)) is not None:
            raise SceneError(msg)
        self.background = _rgb(self.background, "render.background")

    def to_dict(self):
        return {"engine": self.engine, "aa_samples": self.aa_samples,
                "background": _vec_list(self.background)}

    @classmethod
    def from_dict(cls, d):
        _fields(d, "render", (), ("engine", "aa_samples", "background"))
        return cls(**d)


@dataclass
class Scene:
    """Everything the evaluator needs to reproduce a study render."""

    camera: Camera
    lights: list
    materials: list
    objects: list
    render: RenderInfo = field(default_factory=RenderInfo)

    #: The files a loaded scene was read from (scene.json and its NPZ), so a command never
    #: writes over them; () for a scene made in memory.
    files = ()

    def __post_init__(self):
        if not isinstance(self.camera, Camera):
            raise SceneError("camera: expected a Camera")
        for name, items, kind in (("lights", self.lights, Light),
                                  ("materials", self.materials, Material),
                                  ("objects", self.objects, MeshObject)):
            if not isinstance(items, (list, tuple)) or not all(isinstance(x, kind) for x in items):
                raise SceneError(f"{name}: expected a list of {kind.__name__}")
        if not self.materials and self.objects:
            raise SceneError("materials: objects need at least one material")
        for ob in self.objects:
            for k in ob.materials:
                if k >= len(self.materials):
                    raise SceneError(f"objects[{ob.name!r}].materials: index {k} but the scene "
                                     f"has {len(self.materials)} material(s)")
        names = [ob.name for ob in self.objects]
        if len(set(names)) != len(names):
            raise SceneError("objects: object names must be unique")
        if (msg := limits.formula_refusal(self.lights, self.materials)) is not None:
            raise SceneError(f"lights, materials: {msg}")

    # -- serialisation ------------------------------------------------------------------------

    def to_json_dict(self, arrays_name="scene.npz"):
        objects = []
        for i, ob in enumerate(self.objects):
            objects.append({"name": ob.name, "matrix_world": _mat_list(ob.matrix_world),
                            "materials": list(ob.materials), "key": f"objects.{i}"})
        return {"schema": SCHEMA_NAME, "schema_version": SCHEMA_VERSION, "arrays": arrays_name,
                "camera": self.camera.to_dict(), "lights": [x.to_dict() for x in self.lights],
                "materials": [x.to_dict() for x in self.materials], "objects": objects,
                "render": self.render.to_dict()}

    def save(self, json_path):
        """Write ``json_path`` and the NPZ beside it (same stem, ``.npz``)."""
        json_path = Path(json_path)
        npz_path = json_path.with_suffix(".npz")
        arrays = {}
        for i, ob in enumerate(self.objects):
            key = f"objects.{i}"
            arrays[f"{key}.positions"] = ob.positions
            arrays[f"{key}.triangles"] = ob.triangles
            arrays[f"{key}.corner_normals"] = ob.corner_normals
            arrays[f"{key}.material_index"] = ob.material_index
        json_path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(npz_path, **arrays)
        with open(json_path, "w", encoding="utf-8") as f:
            json.dump(self.to_json_dict(npz_path.name), f, indent=1)
        return json_path

    @classmethod
    def load(cls, json_path):
        """Read a scene. Raises :class:`SceneError` (never a raw traceback-worthy exception) for
        a missing, unreadable, malformed or newer-version file."""
        json_path = Path(json_path)
        if json_path.is_dir():
            raise SceneError(f"{json_path}: is a folder, expected a scene .json file")
        try:
            size = json_path.stat().st_size
            if size > MAX_JSON_BYTES:
                raise SceneError(f"{json_path}: {size / 2**20:.0f} MiB is more than a scene file "
                                 f"holds (at most {MAX_JSON_BYTES // 2**20} MiB: the arrays "
                                 f"belong in the NPZ)")
            with open(json_path, encoding="utf-8") as f:
                doc = json.load(f, object_pairs_hook=_unique_keys)
        except FileNotFoundError:
            raise SceneError(f"{json_path}: no such scene file") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise SceneError(f"{json_path}: cannot read the scene file ({exc})") from None
        except json.JSONDecodeError as exc:
            raise SceneError(f"{json_path}: not valid JSON ({exc.msg} at line {exc.lineno})") \
                from None
        except _DuplicateKey as exc:
            raise SceneError(f"{json_path}: the key {exc.args[0]!r} appears twice in one object "
                             f"(JSON readers would keep only one of them): remove one") from None
        except RecursionError:
            raise SceneError(f"{json_path}: nested too deeply to be a scene file") from None
        except ValueError as exc:  # e.g. an integer of more digits than Python converts
            raise SceneError(f"{json_path}: not a valid scene file ({exc})") from None
        scene = cls.from_json_dict(doc, json_path.parent)
        scene.files = (json_path, *scene.files)
        return scene

    @classmethod
    def from_json_dict(cls, doc, folder="."):
        _fields(doc, "scene", ("schema", "schema_version", "camera", "lights", "materials",
                               "objects"), ("arrays", "render"))
        if doc["schema"] != SCHEMA_NAME:
            raise SceneError(f"schema: expected {SCHEMA_NAME!r}, got {doc['schema']!r}")
        version = _integer(doc["schema_version"], "schema_version", minimum=1)
        if version > SCHEMA_VERSION:
            raise SceneError(f"schema_version: the file is version {version}, this evaluator "
                             f"reads version {SCHEMA_VERSION}: upgrade blender_phong")
        for key in ("lights", "materials", "objects"):
            if not isinstance(doc[key], list):
                raise SceneError(f"{key}: expected a list")
        camera = Camera.from_dict(doc["camera"])
        lights = [Light.from_dict(d, i) for i, d in enumerate(doc["lights"])]
        materials = [Material.from_dict(d, i) for i, d in enumerate(doc["materials"])]
        entries = []
        for i, d in enumerate(doc["objects"]):
            d = _named_fields(d, "objects", i, ("matrix_world", "materials", "key"))
            entries.append((d, _string(d["key"], f"objects[{d['name']!r}].key")))
        wanted = [f"{key}.{a}" for _, key in entries for a in MESH_ARRAYS]
        arrays = {}
        if entries:
            npz_path = _arrays_path(doc.get("arrays", "scene.npz"), folder)
            arrays = _load_npz(npz_path, wanted)
        objects = []
        for d, key in entries:
            name = d["name"]
            absent = [a for a in MESH_ARRAYS if f"{key}.{a}" not in arrays]
            if absent:
                raise SceneError(f"objects[{name!r}]: array(s) {', '.join(absent)} missing from "
                                 f"the NPZ under key {key!r}")
            objects.append(MeshObject(name=name, matrix_world=d["matrix_world"],
                                      materials=d["materials"],
                                      **{a: arrays[f"{key}.{a}"] for a in MESH_ARRAYS}))
        render = RenderInfo.from_dict(doc.get("render", {}))
        scene = cls(camera=camera, lights=lights, materials=materials, objects=objects,
                    render=render)
        scene.files = (npz_path,) if entries else ()
        return scene
