"""The real-Blender tier: a Blender *program* (Debian's 5.2 in the CI chroot, or
``$PHONG_REAL_BLENDER``), its extension installer, its own Python and libraries, its GUI.

One session fixture builds the extension zip as a user would (``python -m
tools.build_extension``, checked by the running Blender's own validator), copies the project
into a work folder Blender can see, and installs the zip with ``blender --command extension
install-file -r user_default --enable`` into a fresh ``BLENDER_USER_RESOURCES``. Every test then
runs Blender with that user folder, so the add-on it drives is the installed extension.

Screenshots and other pictures a person should look at are copied to ``out/test/real-blender/``.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from tools.real_blender import RealBlender, RealBlenderError  # noqa: E402

#: Where pictures worth keeping go (the CI keeps out/).
ARTEFACTS = REPO / "out" / "test" / "real-blender"


@dataclass
class Session:
    rb: RealBlender
    project: Path        # host path of the project copy
    user: Path           # host path of the fresh BLENDER_USER_RESOURCES
    zip: Path            # host path of the extension zip
    version: str         # "5.2.2"

    def env(self, **extra):
        return {"BLENDER_USER_RESOURCES": self.rb.path(self.user), **extra}

    def blender(self, args, timeout=600, env=None, cwd=None):
        """``blender ARGS`` with the installed extension; returns the CompletedProcess."""
        return self.rb.run([self.rb.blender, *args], env=self.env(**(env or {})),
                           timeout=timeout, cwd=cwd)

    def path(self, host):
        return self.rb.path(host)

    def folder(self, name):
        """A fresh folder under the work folder; returns its host path."""
        folder = self.rb.work / name
        if folder.exists():
            shutil.rmtree(folder)
        folder.mkdir(parents=True)
        return folder


@pytest.fixture(scope="session")
def real(request):
    mode = request.config.getoption("--real-blender")
    try:
        rb = RealBlender()
    except RealBlenderError as exc:
        if mode == "require":
            pytest.fail(f"the real-Blender tier is required (--real-blender=require): {exc}",
                        pytrace=False)
        pytest.skip(str(exc))
    ARTEFACTS.mkdir(parents=True, exist_ok=True)
    project = rb.copy_project()
    assert rb.validator() is not None, "this Blender has no extension validator (bl_pkg)"
    manifest = rb.work / "user" / "extensions" / "user_default" / "phong_study" / \
        "blender_manifest.toml"
    for attempt in range(2):
        zip_path, _, install = rb.install_extension()
        if manifest.is_file():
            break
        # Seen once on a loaded machine: the installer exited 0 having printed and installed
        # nothing. Said out loud, then tried once more.
        warnings.warn(f"the extension installer installed nothing (attempt {attempt + 1}, exit "
                      f"{install.returncode}, stdout {install.stdout[-300:]!r}, stderr "
                      f"{install.stderr[-300:]!r})", stacklevel=1)
    session = Session(rb, project, rb.work / "user", zip_path, "")
    assert install.returncode == 0 and manifest.is_file(), (
        install.returncode, install.stdout[-2000:], install.stderr[-2000:])
    version = session.blender(["--background", "--factory-startup", "--python-expr",
                               "import bpy; print('VERSION', bpy.app.version_string)"])
    session.version = next(line.split()[1] for line in version.stdout.splitlines()
                           if line.startswith("VERSION"))
    request.config.phong_real_blender = f"real Blender {session.version} ({rb.kind})"
    yield session
    if os.environ.get("PHONG_KEEP_REAL_BLENDER"):
        print(f"\nreal-Blender work folder kept: {rb.work}")
    else:
        rb.cleanup()


def emitted(stdout, marker="PHONG_RESULT "):
    """The JSON a Blender-side script printed on its last ``PHONG_RESULT`` line, or None."""
    lines = [s for s in stdout.splitlines() if s.startswith(marker)]
    return json.loads(lines[-1][len(marker):]) if lines else None


def keep(path, name=None):
    """Copy a picture into out/test/real-blender/ for people to look at; returns the copy."""
    ARTEFACTS.mkdir(parents=True, exist_ok=True)
    target = ARTEFACTS / (name or Path(path).name)
    shutil.copy(path, target)
    return target
