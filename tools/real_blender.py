"""Run a real Blender program (not the bpy wheel): the CI's Debian chroot, or a binary you name.

    python -m tools.real_blender [--root ROOT] -- blender --version     # a command inside it

The chroot (built and reused by ``.ci/real-blender ROOT``) holds Debian's own Blender, the way a
Linux distribution ships it: system Python, system OpenImageIO, no OSL, plus Xvfb, xdotool and
ImageMagick for GUI sessions. ``$PHONG_REAL_BLENDER=/path/to/blender`` runs a Blender on this
machine instead (a blender.org build, say); GUI sessions then need Xvfb, xdotool and ImageMagick
on this machine too.

Every call into the chroot runs in namespaces of its own (``unshare``): its ``/proc`` and
``/tmp`` are mounted inside that mount namespace only, never visible to the rest of the machine,
and vanish with the call, even when it is killed, so the root is never copied or measured with
``/proc`` mounted in it. A PID namespace ends every process of the call (Xvfb, Blender, the
evaluator child) when it ends, and a network namespace keeps each call's X server apart.
"""

from __future__ import annotations

import argparse
import os
import shlex
import shutil
import subprocess
import sys
import tarfile
import uuid
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: Where the chroot lives: outside every clone, so a second run on the machine reuses it.
DEFAULT_ROOT = Path(os.environ.get("PHONG_BLENDER_ROOT")
                    or Path.home() / ".cache" / "phong-study" / "blender-root")
#: What a call inside the chroot sees of the environment (nothing else leaks in from the host).
BASE_ENV = {"PATH": "/usr/local/bin:/usr/bin:/bin", "HOME": "/root", "LANG": "C.UTF-8",
            "LC_ALL": "C.UTF-8", "TERM": "dumb"}
#: Project files copied into a work folder (what the tests and demos need, not the venvs).
PROJECT_FILES = ("addon", "blender_phong", "demo_scenes", "tests", "tools", "pyproject.toml")


class RealBlenderError(RuntimeError):
    """No real Blender to run; the message says what to do."""


class RealBlender:
    """A real Blender program and a place to run it.

    ``path(p)`` is where Blender sees host path ``p``; ``run(argv)`` runs a command with Blender
    on PATH. In the chroot, ``work`` is a fresh folder under the root (copy files there); with a
    host binary, a fresh folder under ``$TMPDIR``.
    """

    def __init__(self, root: Path | None = None, binary: str | None = None):
        binary = binary if binary is not None else os.environ.get("PHONG_REAL_BLENDER")
        self.binary = binary or None
        self.root = None if self.binary else Path(root or DEFAULT_ROOT)
        if self.root is not None:
            if not (self.root / ".phong-ready").is_file():
                raise RealBlenderError(
                    f"no real Blender chroot at {self.root}: build it with "
                    f"`.ci/real-blender {self.root}` (make test does), or set "
                    "PHONG_REAL_BLENDER=/path/to/blender")
            if shutil.which("unshare") is None:
                raise RealBlenderError("`unshare` (util-linux) is needed to enter the chroot")
            if os.geteuid() != 0:
                raise RealBlenderError("entering the real Blender chroot needs root (unshare, "
                                       "mount, chroot): run as root or set PHONG_REAL_BLENDER")
            base = self.root / "root"
        else:
            if shutil.which(self.binary) is None:
                raise RealBlenderError(f"PHONG_REAL_BLENDER={self.binary}: no such program")
            base = Path(os.environ.get("TMPDIR", "/tmp"))
        self.work = base / f"phong-{os.getpid()}-{uuid.uuid4().hex[:8]}"
        self.work.mkdir(parents=True)

    @property
    def kind(self) -> str:
        return "host" if self.binary else "chroot"

    @property
    def blender(self) -> str:
        """The Blender command as seen inside."""
        return self.binary or "/usr/bin/blender"

    def path(self, host_path) -> str:
        """Where Blender sees ``host_path`` (which must be under ``work`` in the chroot)."""
        host_path = Path(host_path).resolve()
        if self.root is None:
            return str(host_path)
        root = self.root.resolve()
        if root not in host_path.parents:
            raise ValueError(f"{host_path} is outside the chroot {root}")
        return "/" + str(host_path.relative_to(root))

    def host(self, inside: str) -> Path:
        """The host path of a path as Blender sees it."""
        return Path(inside) if self.root is None else self.root / str(inside).lstrip("/")

    def copy_project(self, source: Path = ROOT) -> Path:
        """Copy the project's sources into ``work/project`` (never a bind mount: the root may be
        copied or cleaned while the clone is in use). Returns the host path."""
        dest = self.work / "project"
        dest.mkdir(exist_ok=True)
        skip = {"__pycache__", ".pytest_cache", ".ruff_cache"}

        def keep(info):
            return None if any(part in skip for part in Path(info.name).parts) else info

        tmp = self.work / ".project.tar"
        with tarfile.open(tmp, "w") as tar:
            for name in PROJECT_FILES:
                if (source / name).exists():
                    tar.add(source / name, arcname=name, filter=keep)
        with tarfile.open(tmp) as tar:
            tar.extractall(dest, filter="data")
        tmp.unlink()
        return dest

    def command(self, argv: list[str], env: dict | None = None, cwd: str | None = None
                ) -> list[str]:
        """The host command line that runs ``argv`` inside (with ``env`` added to BASE_ENV)."""
        full_env = {**BASE_ENV, **(env or {})}
        if self.root is None:
            return list(argv)
        root = str(self.root.resolve())
        assignments = [f"{k}={v}" for k, v in full_env.items()]
        inner = ["chroot", root, "env", "-i", *assignments]
        if cwd:
            inner += ["sh", "-c", 'cd "$0" && exec "$@"', cwd]
        inner += list(argv)
        # Mounts made inside the new mount namespace stay there (unshare makes it private).
        setup = (f"mount -t proc proc {shlex.quote(root)}/proc && "
                 f"mount -t tmpfs tmpfs {shlex.quote(root)}/tmp && exec \"$@\"")
        return ["unshare", "--mount", "--pid", "--net", "--fork", "--kill-child",
                "sh", "-c", setup, "sh", *inner]

    def run(self, argv: list[str], *, env: dict | None = None, cwd: str | None = None,
            timeout: float | None = None, capture: bool = True) -> subprocess.CompletedProcess:
        """Run ``argv`` (paths as Blender sees them) and wait for it."""
        host_env = None
        if self.root is None:
            host_env = {**os.environ, **BASE_ENV, **(env or {})}
            host_env["PATH"] = os.environ.get("PATH", BASE_ENV["PATH"])
        return subprocess.run(self.command(argv, env, cwd), env=host_env, cwd=None
                              if self.root is not None else cwd, capture_output=capture,
                              text=True, timeout=timeout)

    def cleanup(self) -> None:
        """Remove ``work`` (nothing is mounted on the host side, so this is a plain delete)."""
        shutil.rmtree(self.work, ignore_errors=True)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m tools.real_blender",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--root", type=Path, default=None, help=f"the chroot (default {DEFAULT_ROOT})")
    p.add_argument("argv", nargs=argparse.REMAINDER, help="the command to run inside")
    args = p.parse_args(argv)
    command = [a for a in args.argv if a != "--"] or ["blender", "--version"]
    try:
        rb = RealBlender(args.root)
    except RealBlenderError as exc:
        print(f"real_blender: {exc}", file=sys.stderr)
        return 2
    try:
        return rb.run(command, capture=False).returncode
    finally:
        rb.cleanup()


if __name__ == "__main__":
    sys.exit(main())
