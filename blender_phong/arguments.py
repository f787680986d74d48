"""Command-line pieces every command line of the project shares (``blender-phong``, the bench,
the headless render): the parser whose errors are one line, argument types, output folders
checked before any long work, and the checks of a study render request.
"""

from __future__ import annotations

import argparse
import errno
import math
import os
import sys
from pathlib import Path

from . import limits, variants


class CLIError(Exception):
    """Bad input found by a command line itself (arguments, folders)."""


class Parser(argparse.ArgumentParser):
    """argparse prints a usage block and exits on a bad argument; every other bad input is one
    line, so its errors surface as :class:`CLIError` for the entry point to report."""

    #: the subcommands' names, in the order of ``--help`` (set by the builder of a parser
    #: with subcommands, ``cli.build_parser``)
    commands: list[str]

    def error(self, message):
        raise CLIError(f"{message} (see `{self.prog} --help`)")

    def _print_message(self, message, file=None):
        # argparse swallows OSError here, so `--help` into a closed pipe would exit 0 with
        # nothing printed; the entry point reports it instead (one line, exit 2)
        if message:
            (file or sys.stderr).write(message)


def one_line(exc):
    """The message of a bad-input exception as one line (whatever it held), for
    ``PROG: error: <line>``."""
    if isinstance(exc, MemoryError) and not str(exc):
        return "out of memory"
    if isinstance(exc, OSError) and exc.filename is not None:
        return f"{exc.filename}: {exc.strerror or exc}"
    return " ".join(str(exc).split()) or type(exc).__name__


def positive_int(text):
    """argparse type: a whole number >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {value}")
    return value


def nonnegative_float(text):
    """argparse type: a finite number >= 0."""
    value = _float(text)
    if not (value >= 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, got {text}")
    return value


def tolerance(text):
    """argparse type: a tolerance, a number > 0 (0 would judge float renders bit for bit) and at
    most :data:`limits.MAX_TOLERANCE`."""
    value = _float(text)
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text}")
    if value > limits.MAX_TOLERANCE:
        raise argparse.ArgumentTypeError(f"expected at most {limits.MAX_TOLERANCE:.3g} (no two "
                                         f"float32 renders differ by more), got {text}")
    return value


def _float(text):
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None


#: Folders :func:`out_folder` made in this process, in the order it made them: a command that
#: is refused or interrupted afterwards removes the ones still empty (:func:`remove_made`).
MADE: list[Path] = []


def out_folder(folder, what="output folder", create=True):
    """Make ``folder`` if needed (``create``) and make sure it can be written, before any long
    work; with ``create=False`` only check that it could be made and written.

    Returns it as a Path; raises :class:`CLIError` naming the folder and what is wrong.
    """
    if folder is None or str(folder) == "":
        raise CLIError(f"the {what} is empty: name a folder")
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise CLIError(f"{folder}: the {what} is a file, not a folder")
    if not folder.exists():
        parent = folder.absolute().parent
        while not parent.exists():
            parent = parent.parent
        if not parent.is_dir():
            raise CLIError(f"{folder}: cannot create the {what} ({os.strerror(errno.ENOTDIR)})")
        if not os.access(parent, os.W_OK | os.X_OK):
            raise CLIError(f"{folder}: cannot create the {what} in {parent} "
                           f"({os.strerror(errno.EACCES)})")
        if not create:
            return folder
        missing = [p for p in [folder.absolute(), *folder.absolute().parents] if not p.exists()]
        try:
            folder.mkdir(parents=True, exist_ok=True)  # another run may make it meanwhile
        except OSError as exc:
            raise CLIError(f"{folder}: cannot create the {what} ({exc.strerror or exc})") \
                from None
        MADE.extend(reversed(missing))
    if not os.access(folder, os.W_OK | os.X_OK):
        raise CLIError(f"{folder}: the {what} is not writable")
    return folder


def remove_made():
    """Remove the folders :func:`out_folder` made that are still empty, deepest first."""
    for folder in reversed(MADE):
        try:
            folder.rmdir()
        except OSError:
            pass
    MADE.clear()


def check_render_request(blend, demo, backend, engine, resolution, samples):
    """Refuse (:class:`CLIError`) a study render request that cannot be rendered and verified:
    the same checks for ``blender-phong render`` before it starts Blender and for the headless
    entry it starts.

    blend : path of the .blend or None; demo : a built-in scene's name or None (exactly one);
    resolution : (W, H) or None (the .blend's own); samples : anti-aliasing samples or None.
    """
    if blend is None and demo is None:
        raise CLIError("give a SCENE.blend to render or --demo NAME for a built-in scene")
    if blend is not None and demo is not None:
        raise CLIError("give either SCENE.blend or --demo NAME, not both")
    if demo is not None and demo not in variants.RENDER_DEMOS:
        raise CLIError(f"--demo {demo!r}: the built-in Blender scenes are "
                       f"{', '.join(variants.RENDER_DEMOS)} (the evaluator's own are "
                       f"`blender-phong demo NAME`)")
    if blend is not None:
        blend = Path(blend)
        if not blend.is_file():
            raise CLIError(f"{blend}: no such .blend file")
        if blend.suffix.lower() != ".blend":
            raise CLIError(f"{blend}: expected a .blend file")
    if not variants.renders_in(backend, engine):
        raise CLIError(f"the {backend} backend runs in "
                       f"{' or '.join(variants.BACKEND_ENGINES[backend.lower()]).title()} only: "
                       f"use --engine cycles or --backend nodes")
    if resolution is not None:
        for name, n in zip(("--resolution W", "--resolution H"), resolution):
            if (msg := limits.side_refusal(name, n, limits.MIN_RENDER_SIDE)) is not None:
                raise CLIError(msg)
        if (msg := limits.evaluation_refusal(*resolution, 0, samples or 1)) is not None:
            raise CLIError(f"--resolution {resolution[0]} {resolution[1]}: {msg}, so the render "
                           f"could not be verified: lower the resolution")
    if samples is not None and (msg := limits.samples_refusal("--samples", samples)) is not None:
        raise CLIError(msg)
