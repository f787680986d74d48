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


def import_graph(folder: Path) -> dict[str, set[str]]:
    """Each module of the package in ``folder`` → the package's modules it imports (relative
    imports anywhere in the file, a function's deferred import included)."""
    import ast

    names = {p.stem for p in folder.glob("*.py")}
    graph = {}
    for path in folder.glob("*.py"):
        deps = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.level == 1:
                deps |= ({node.module.split(".")[0]} if node.module
                         else {a.name for a in node.names})
        graph[path.stem] = (deps & names) - {path.stem}
    return graph


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected groups of more than one module (Tarjan's algorithm)."""
    index, low, stack, on, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                found.append(sorted(group))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_the_core_has_no_import_cycle():
    graph = import_graph(CORE)
    assert len(graph) > 30 and graph["stream"] >= {"evaluate", "compare"}  # the graph is read
    assert import_cycles(graph) == []


def test_the_cycle_check_finds_a_planted_cycle(tmp_path):
    (tmp_path / "a.py").write_text("from . import b\n")
    (tmp_path / "b.py").write_text("def f():\n    from .c import g\n")
    (tmp_path / "c.py").write_text("from .a import x\n")
    (tmp_path / "d.py").write_text("from . import a\n")
    assert import_cycles(import_graph(tmp_path)) == [["a", "b", "c"]]


def test_no_core_module_is_over_600_lines():
    long = {p.name: n for p in CORE.glob("*.py")
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > 600}
    assert long == {}
