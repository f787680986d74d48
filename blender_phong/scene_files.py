"""Reading a scene's files safely: the JSON's keys (each once) and the NPZ beside it (a
regular file in the same folder, every member's header read and its memory checked before its
data, nothing that needs pickle); :class:`SceneError` for everything else.
"""

from __future__ import annotations

import zipfile
import zlib
from pathlib import Path

import numpy as np

from . import limits
from .scene_checks import SceneError, _shown, _string

#: The NPZ arrays of one mesh object, each stored as ``<key>.<name>``.
MESH_ARRAYS = ("positions", "triangles", "corner_normals", "material_index")

#: A scene.json holds only the description; its largest real use is a few kB per object. A file
#: over this size is refused before it is parsed.
MAX_JSON_BYTES = 64 * 2**20


class _DuplicateKey(ValueError):
    pass


def _unique_keys(pairs):
    """``object_pairs_hook`` for json.load: a key given twice is an error, not a silent last
    wins."""
    out = {}
    for key, value in pairs:
        if key in out:
            raise _DuplicateKey(key)
        out[key] = value
    return out


def _arrays_path(name, folder):
    """The scene's NPZ: a file name beside the JSON (no folder part, no link leading elsewhere),
    a regular file."""
    name = _string(name, "arrays")
    if not name or name in (".", "..") or "/" in name or "\\" in name or "\x00" in name:
        raise SceneError(f"arrays: expected the name of a file beside the scene file (like "
                         f"'scene.npz'), got {_shown(name)}")
    folder = Path(folder)
    path = folder / name
    if not path.exists():
        raise SceneError(f"{path}: the scene's array file is missing")
    if path.resolve().parent != folder.resolve():
        raise SceneError(f"arrays: {path} leads outside the scene's folder (a link): put the "
                         f"NPZ itself beside the scene file")
    if not path.is_file():
        raise SceneError(f"arrays: {path} is not a regular file: expected the scene's NPZ")
    return path


def _load_npz(path, wanted):
    """The arrays named ``wanted`` (those present) from the NPZ at ``path``.

    Each member's header (dtype, shape) is read before its data, so an array that would need
    pickle, or more memory than there is, is refused before anything is allocated; members the
    scene does not use are never read.
    """
    try:
        with zipfile.ZipFile(path) as zf:
            members = {info.filename: info for info in zf.infolist()}
            chosen = {name: members[name + ".npy"] for name in wanted
                      if name + ".npy" in members}
            for info in chosen.values():
                _readable_member(info, path)
            headers = {name: _npy_header(zf, info, path) for name, info in chosen.items()}
            need = sum(int(np.prod(shape, dtype=object)) * dtype.itemsize
                       for dtype, shape in headers.values())
            if (msg := limits.memory_refusal(f"{path}: its arrays", need)) is not None:
                raise SceneError(msg)
            with np.load(path, allow_pickle=False) as npz:
                return {name: npz[name] for name in chosen}
    except ValueError as exc:
        if isinstance(exc, SceneError):
            raise
        raise SceneError(f"{path}: not a valid NPZ ({exc})") from None
    except (OSError, zipfile.BadZipFile, EOFError, KeyError) as exc:
        raise SceneError(f"{path}: not a valid NPZ ({exc})") from None
    except (NotImplementedError, RuntimeError, zlib.error, *_LZMA_ERROR) as exc:
        if isinstance(exc, RecursionError):  # what else zipfile cannot read, but not a bug
            raise
        raise SceneError(f"{path}: not a readable NPZ ({exc})") from None


try:  # a corrupt lzma member's error is not an OSError (bzip2's and zlib's are caught above)
    from lzma import LZMAError
    _LZMA_ERROR: tuple[type[Exception], ...] = (LZMAError,)
except ImportError:  # a Python built without lzma: zipfile cannot read such members at all
    _LZMA_ERROR = ()

#: The zip compression methods Python's zipfile reads (np.savez writes 0, savez_compressed 8).
READABLE_ZIP_METHODS = {zipfile.ZIP_STORED: "stored", zipfile.ZIP_DEFLATED: "deflate",
                        zipfile.ZIP_BZIP2: "bzip2", zipfile.ZIP_LZMA: "lzma"}


def _readable_member(info, path):
    """Refuse, by name, an NPZ member zipfile cannot read: encrypted, or compressed with a
    method it does not know."""
    if info.flag_bits & 0x1:
        raise SceneError(f"{path}: member {info.filename!r} is encrypted, and the scene's "
                         f"arrays are read without a password: re-export the scene (np.savez)")
    if info.compress_type not in READABLE_ZIP_METHODS:
        raise SceneError(f"{path}: member {info.filename!r} uses zip compression method "
                         f"{info.compress_type}, which cannot be read (only "
                         f"{', '.join(READABLE_ZIP_METHODS.values())}): re-export the scene "
                         f"(np.savez)")


def _npy_header(zf, info, path):
    """(dtype, shape) of one .npy member, from its header only."""
    with zf.open(info) as f:
        try:
            version = np.lib.format.read_magic(f)
            if version == (1, 0):
                shape, _, dtype = np.lib.format.read_array_header_1_0(f)
            else:
                shape, _, dtype = np.lib.format.read_array_header_2_0(f)
        except ValueError as exc:
            raise SceneError(f"{path}: member {info.filename!r} is not a valid .npy array "
                             f"({exc})") from None
    if dtype.hasobject:
        raise SceneError(f"{path}: member {info.filename!r} holds Python objects, which would "
                         f"need pickle to load; refusing it (re-export the scene)")
    return dtype, shape
