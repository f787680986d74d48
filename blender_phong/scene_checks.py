"""Validation of a scene's fields: each validator returns the cleaned value or raises
:class:`SceneError` naming the field and what was expected (``docs/scene-format.md``), so a bad
file gives one clear message rather than a NaN image.
"""

from __future__ import annotations

import math

import numpy as np

from . import limits


class SceneError(ValueError):
    """A scene file or scene value is invalid. The message names the field."""


# ---------------------------------------------------------------------------------------------
# small validators: each returns the cleaned value or raises SceneError naming the field


def _number(value, name, *, minimum=None, maximum=None, strict_min=False):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise SceneError(f"{name}: expected a number, got {_shown(value)}")
    try:
        value = float(value)
    except OverflowError:
        raise SceneError(f"{name}: expected a finite number, got an integer of "
                         f"{len(str(abs(int(value))))} digits") from None
    if not math.isfinite(value):
        raise SceneError(f"{name}: expected a finite number, got {value}")
    if minimum is not None and (value <= minimum if strict_min else value < minimum):
        op = ">" if strict_min else ">="
        raise SceneError(f"{name}: expected a number {op} {minimum}, got {value}")
    if maximum is not None and value > maximum:
        raise SceneError(f"{name}: expected a number <= {maximum}, got {value}")
    return value


def _integer(value, name, *, minimum=None, maximum=None):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise SceneError(f"{name}: expected an integer, got {_shown(value)}")
    value = int(value)
    if minimum is not None and value < minimum:
        raise SceneError(f"{name}: expected an integer >= {minimum}, got {value}")
    if maximum is not None and value > maximum:
        raise SceneError(f"{name}: expected an integer <= {maximum}, got {value}")
    return value


def _choice(value, name, choices):
    if isinstance(value, (dict, list)) or value not in choices:
        raise SceneError(f"{name}: expected one of {', '.join(map(repr, choices))}, got "
                         f"{_shown(value)}")
    return value


def _string(value, name):
    if not isinstance(value, str):
        raise SceneError(f"{name}: expected a string, got {_shown(value)}")
    return value


def _shown(value, limit=60):
    """``value`` for a message: its repr, cut short (a file may hold anything, any length)."""
    try:
        text = repr(value)
    except (ValueError, RecursionError):  # an int too long to print, a deep structure
        text = f"a {type(value).__name__}"
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _floats(value, name, n, what):
    """(n,) float64 from a list of n numbers, or SceneError naming ``what`` they are."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise SceneError(f"{name}: expected {what} ({n} numbers), got {_shown(value)}") from None
    if arr.shape != (n,):
        raise SceneError(f"{name}: expected {what} ({n} numbers), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise SceneError(f"{name}: expected finite numbers for {what}, got {arr.tolist()}")
    if np.any(arr < 0):
        raise SceneError(f"{name}: expected {what} >= 0, got {arr.tolist()}")
    return arr


def _rgb(value, name):
    return _floats(value, name, 3, "[r, g, b] (linear RGB)")


def _matrix(value, name):
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise SceneError(f"{name}: expected a 4x4 matrix of numbers") from None
    if arr.shape != (4, 4):
        raise SceneError(f"{name}: expected a 4x4 matrix, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise SceneError(f"{name}: expected finite matrix entries (found NaN or inf)")
    if not np.allclose(arr[3], (0.0, 0.0, 0.0, 1.0)):
        raise SceneError(f"{name}: expected an affine matrix (last row 0 0 0 1), got {arr[3]}")
    if limits.is_singular(arr[:3, :3]):
        raise SceneError(f"{name}: the matrix is singular (zero scale): cannot transform normals")
    return arr


def _world_bound(name, points):
    """SceneError when world-space ``points`` lie beyond :data:`limits.MAX_COORDINATE`."""
    if (msg := limits.coordinate_refusal(name, points)) is not None:
        raise SceneError(msg)


def _fields(data, name, required, optional=(), *, doc="docs/scene-format.md",
            error=SceneError):
    """``data`` must be an object with every ``required`` key and no key beyond ``optional``;
    else ``error`` naming the field (and ``doc``, where the keys are listed)."""
    if not isinstance(data, dict):
        raise error(f"{name}: expected an object, got {type(data).__name__}")
    missing = [k for k in required if k not in data]
    if missing:
        raise error(f"{name}: missing field(s) {', '.join(missing)}")
    unknown = [k for k in data if k not in required and k not in optional]
    if unknown:
        raise error(f"{name}: unknown field(s) {', '.join(unknown)} (see {doc})")


def _named_fields(data, kind, i, required, optional=()):
    """``data`` (the i-th entry of the scene's ``kind`` list) checked by :func:`_fields`, as a
    new dict whose ``name`` defaults to ``#i``."""
    name = data.get("name", f"#{i}") if isinstance(data, dict) else f"#{i}"
    _fields(data, f"{kind}[{name!r}]", required, ("name",) + tuple(optional))
    return {"name": name, **data}


def _vec_list(arr):
    return [float(x) for x in arr]


def _mat_list(arr):
    return [[float(x) for x in row] for row in arr]


