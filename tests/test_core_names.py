"""The core names nothing above it: no module, docstring or comment of ``blender_phong/`` (the
evaluator and the verdict, shipped alone in the extension's wheel) names the add-on, the
classroom demos, the bench, the command line that drives Blender, or a path into a checkout.
A name in the source is a dependency waiting to happen (a path that exists in the repository
and not in the wheel), so the check reads the text, not only the imports (tests/test_purity.py
checks those)."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CORE = ROOT / "blender_phong"

#: What the core's text must not hold: each a package or folder above the core, or a climb out
#: of the package's own folder (the checkout beside it).
FORBIDDEN = {
    "the add-on package": r"\bphong_study\b",
    "the add-on folder": r"\baddon\b",
    "the classroom demos": r"\bdemo_scenes\b",
    "the bench": r"\bphong_bench\b",
    "the command line above the core": r"\bphong_cli\b",
    "a path out of the package": r"__file__[^\n]*\.parent\.parent|parents\[[1-9]\]|\.\./",
}


def offences(folder: Path) -> list[str]:
    """``path:line: what`` for every forbidden name in the text files under ``folder``."""
    found = []
    for path in sorted(folder.rglob("*")):
        # bytecode (and the temporary files Python writes it through) is not source
        if not path.is_file() or "__pycache__" in path.parts or path.suffix in (".pyc", ".pyo"):
            continue
        text = path.read_text(encoding="utf-8")
        for what, pattern in FORBIDDEN.items():
            for m in re.finditer(pattern, text):
                line = text.count("\n", 0, m.start()) + 1
                found.append(f"{path.relative_to(folder.parent)}:{line}: {what} ({m[0]})")
    return found


def test_the_core_names_nothing_above_it():
    files = [p for p in CORE.rglob("*.py")]
    assert len(files) > 20  # the walk read the real package
    assert offences(CORE) == []


def test_the_check_finds_each_name(tmp_path):
    pkg = tmp_path / "core"
    pkg.mkdir()
    (pkg / "a.py").write_text('"""Run by phong_study.headless."""\n'
                              'HERE = Path(__file__).resolve().parent.parent / "addon"\n')
    (pkg / "b.py").write_text("# see demo_scenes/x.py and `python -m phong_bench`\n"
                              "from phong_cli import cli\nROOT = Path(__file__).parents[1]\n")
    (pkg / "page.html").write_text('<a href="../README.md">up</a>\n')
    (pkg / "fine.py").write_text("# the add-on's Verify; phong_study_normal; PHONG_STUDY_DEMOS\n"
                                 "parent = parent.parent\n")
    found = offences(pkg)
    assert sorted(f.split(": ", 1)[1] for f in found) == sorted([
        "the add-on package (phong_study)",
        "the add-on folder (addon)",
        "a path out of the package (__file__).resolve().parent.parent)",
        "the classroom demos (demo_scenes)",
        "the bench (phong_bench)",
        "the command line above the core (phong_cli)",
        "a path out of the package (parents[1])",
        "a path out of the package (../)",
    ])
    assert not [f for f in found if f.startswith("core/fine.py")]


# No import cycle in the core (nor anywhere in the project): tests/test_purity.py.


def test_no_core_module_is_over_600_lines():
    long = {p.name: n for p in CORE.glob("*.py")
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > 600}
    assert long == {}
