"""Command-line pieces shared by ``blender-phong`` and its bench (``phong_bench``): the parser
whose errors are one line, argument types, and output folders checked before any long work.
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path


class CLIError(Exception):
    """Bad input found by a command line itself (arguments, folders)."""


class Parser(argparse.ArgumentParser):
    """argparse prints a usage block and exits on a bad argument; every other bad input is one
    line, so its errors surface as :class:`CLIError` for the entry point to report."""

    def error(self, message):
        raise CLIError(f"{message} (see `{self.prog} --help`)")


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
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (value >= 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, got {text}")
    return value


def out_folder(folder, what="output folder"):
    """Create ``folder`` if needed and make sure it can be written, before any long work.

    Returns it as a Path; raises :class:`CLIError` naming the folder and what is wrong.
    """
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise CLIError(f"{folder}: the {what} is a file, not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CLIError(f"{folder}: cannot create the {what} ({exc.strerror or exc})") from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise CLIError(f"{folder}: the {what} is not writable")
    return folder
