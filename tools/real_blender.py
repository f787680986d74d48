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
import contextlib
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
PROJECT_FILES = ("addon", "blender_phong", "phong_cli", "benchmarks", "demo_scenes", "tests",
                 "tools", "pyproject.toml")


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

    def validator(self) -> Path | None:
        """This Blender's own extension validator (bl_pkg's blender_ext.py), host path."""
        if self.root is not None:
            hits = sorted(self.root.glob("usr/share/blender/scripts/addons_core/bl_pkg/cli/"
                                         "blender_ext.py"))
        else:
            hits = sorted(Path(shutil.which(self.binary)).resolve().parent.glob(
                "*/scripts/addons_core/bl_pkg/cli/blender_ext.py"))
        return hits[-1] if hits else None

    def python_version(self) -> str:
        """The running Blender's Python, "3.14" (asked of Blender itself)."""
        proc = self.run([self.blender, "--background", "--factory-startup", "--python-expr",
                         "import sys; print('PHONG_PY %d.%d' % sys.version_info[:2])"],
                        timeout=300)
        found = [line.split()[1] for line in proc.stdout.splitlines()
                 if line.startswith("PHONG_PY ")]
        if not found:
            raise RealBlenderError(f"could not ask Blender for its Python: {proc.stderr[-500:]}")
        return found[0]

    def install_extension(self, build_args: tuple[str, ...] = (), user: str = "user"
                          ) -> tuple[Path, dict, subprocess.CompletedProcess]:
        """Build the extension zip as a user does (``python -m tools.build_extension``, checked
        by this Blender's own validator when it has one) and install it with ``blender
        --command extension install-file -r user_default --enable`` into a fresh user folder
        (``work/<user>``). ``build_args`` go to the build (``--platform linux-x64 --python
        3.14``: the zip with the compiled kernels, the last one it prints). Returns (zip path,
        the environment that selects that user folder, the installer's CompletedProcess)."""
        env = dict(os.environ)
        validator = self.validator()
        build_args = [*build_args, *(["--no-validate"] if validator is None else [])]
        if validator is not None:
            env["BLENDER_EXT_PY"] = str(validator)
        build = subprocess.run([sys.executable, "-m", "tools.build_extension", "--output-dir",
                                str(self.work / "dist"), *build_args], cwd=ROOT,
                               capture_output=True, text=True, env=env)
        if build.returncode != 0:
            raise RealBlenderError(f"building the extension failed: {build.stderr.strip()}")
        zip_path = Path(build.stdout.strip().splitlines()[-1])
        user = self.work / user
        user.mkdir(exist_ok=True)
        blender_env = {"BLENDER_USER_RESOURCES": self.path(user)}
        install = self.run([self.blender, "--command", "extension", "install-file", "-r",
                            "user_default", "--enable", self.path(zip_path)], env=blender_env,
                           timeout=300)
        return zip_path, blender_env, install

    def gui(self, argv: list[str], *, env: dict | None = None, size: str = "1600x1000",
            timeout: float | None = None) -> subprocess.CompletedProcess:
        """Run ``argv`` (Blender with its GUI) on a virtual screen of ``size`` pixels: Xvfb
        on display :99 (each chroot call has its own /tmp and network namespace, so two calls
        never share a display), Mesa's software OpenGL."""
        command = " ".join(shlex.quote(a) for a in argv)
        script = (f"Xvfb :99 -screen 0 {size}x24 -nolisten tcp >/dev/null 2>&1 & xvfb=$!\n"
                  "for i in $(seq 100); do [ -e /tmp/.X11-unix/X99 ] && break; sleep 0.1; done\n"
                  f"DISPLAY=:99 {command}\nstatus=$?\nkill $xvfb\nexit $status\n")
        return self.run(["sh", "-c", script], env=env, timeout=timeout)

    def cleanup(self) -> None:
        """Remove ``work`` (nothing is mounted on the host side, so this is a plain delete)."""
        shutil.rmtree(self.work, ignore_errors=True)

    def __enter__(self) -> RealBlender:
        return self

    def __exit__(self, *exc) -> None:
        self.cleanup()


@contextlib.contextmanager
def with_extension(root: Path | None = None):
    """A real Blender with this checkout copied into its work folder and the extension installed
    from its zip, as a user installs it. Yields (the RealBlender, the environment that selects
    the user folder holding the extension); the work folder goes afterwards. Raises
    RealBlenderError when there is no real Blender to run or the extension does not build."""
    with RealBlender(root) as rb:
        rb.copy_project()
        _, env, _ = rb.install_extension()
        yield rb, env


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m tools.real_blender",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--root", type=Path, default=None, help=f"the chroot (default {DEFAULT_ROOT})")
    p.add_argument("argv", nargs=argparse.REMAINDER, help="the command to run inside")
    args = p.parse_args(argv)
    command = [a for a in args.argv if a != "--"] or ["blender", "--version"]
    try:
        with RealBlender(args.root) as rb:
            return rb.run(command, capture=False).returncode
    except RealBlenderError as exc:
        print(f"real_blender: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
