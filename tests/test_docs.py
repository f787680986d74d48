"""The docs are true and findable: every relative link and image path in README.md and
docs/*.md resolves (anchors included), every page is reachable from the README, every image in
docs/img is shown by a page, and the copyable commands of the shell blocks run.

Every line of every ```sh block is listed below, as run here (the cheap ones: no display, no
long render) or not run, with why; a new command fails ``test_every_shell_command_is_listed``
until it is listed, so none is copied into a page unchecked."""

import importlib.metadata
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from console import console_script

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")

#: Commands run by this file, exactly as the pages write them (comments stripped).
RUN = {
    "python -m tools.build_extension",
    "blender-phong evaluate out/e/scene.json -o out/e/reference.exr",
}
#: README's grading tutorial, run in order by test_grading_commands (alice.png is the
#: instructor's own reference, so a correct student's image).
RUN_GRADING = (
    "blender-phong handout modes -o hw1 --resolution 640 480",
    "blender-phong grade hw1 alice.png",
    "blender-phong explain hw1 --pixel 320 240 alice.png",
    "blender-phong grade hw1 submissions/ -o report/",
)
#: Commands run by this file's slow Blender test (a 320×240 study render and its verify).
RUN_BLENDER = {
    "blender-phong render --demo sphere --mode gouraud --backend osl --engine cycles -o out/g",
    "blender-phong verify out/g",
}
#: Commands not run here, by pattern, and why.
NOT_RUN = [
    (r"make (demo|test|venvs)$", "builds the venvs and runs the suite: the suite is this"),
    (r"source \.venv311/bin/activate$", "changes the calling shell only"),
    (r"git clone <this repository> ", "a placeholder for the repository"),
    (r"blender-phong render my_scene\.blend ", "a placeholder for the user's own .blend"),
    (r"(\.venv311/bin/)?blender-phong bench( -o| --quick| --replot| --reuse-renders)",
     "the Blender sweep (minutes; tests/test_bench.py runs --quick) or a resume of one"),
    (r"blender-phong bench --no-blender ", "the evaluator over the whole sweep: 4 minutes here "
     "(tests/test_bench.py runs the bench)"),
    (r"blender-phong demo (triptych|NAME|\$d) ", "a demo: Cycles renders "
     "(tests/blender/test_demos.py runs every demo both ways)"),
    (r"blender --background --python demo_scenes/NAME\.py", "needs a Blender program "
     "(tests/real_blender runs the demos in one)"),
    (r"for d in .*; do$|done$", "the lesson's loop over every demo at slide size"),
    (r"blender-phong (grade|explain) (hw1|handout/) ", "the grading tutorial's other files "
     "(bob.exr, carol.png, ...): README's sequence is run here, every format and encoding by "
     "tests/test_grading.py"),
    (r"blender-phong handout (modes -o handout/|out/demo )", "another demo or make demo's "
     "study folder (tests/test_handout.py hands out demos and study folders)"),
]


def _slug(heading):
    """GitHub's anchor for a heading: lower case, punctuation dropped, spaces to hyphens."""
    # backticks and asterisks go; underscores stay, as GitHub keeps them (`c_l` → c_l)
    text = re.sub(r"[`*]{1,2}", "", heading.strip().lower())
    return "".join(c for c in text if c.isalnum() or c in " -_").replace(" ", "-")


def _anchors(page):
    return {_slug(m[1]) for m in re.finditer(r"^#{1,6} (.+)$", page.read_text("utf-8"), re.M)}


def _links(page):
    text = re.sub(r"```.*?```", "", page.read_text(encoding="utf-8"), flags=re.S)
    for target in LINK.findall(text):
        if not re.match(r"[a-z]+:", target):
            yield target


def test_every_relative_link_and_image_resolves():
    broken = []
    for page in PAGES:
        for target in _links(page):
            path, _, anchor = target.partition("#")
            dest = (page.parent / path).resolve() if path else page
            if not dest.exists():
                broken.append(f"{page.relative_to(ROOT)}: {target} (no such file)")
            elif anchor and dest.suffix == ".md" and anchor not in _anchors(dest):
                broken.append(f"{page.relative_to(ROOT)}: {target} (no such heading)")
    assert not broken, "\n".join(broken)


def test_every_page_is_reachable_from_the_readme_and_every_image_shown():
    linked = {(p.parent / t.partition("#")[0]).resolve() for p in PAGES for t in _links(p)}
    orphans = [p.name for p in PAGES[1:] if p.resolve() not in linked]
    assert not orphans, f"pages no page links to: {orphans}"
    readme = {(ROOT / t.partition("#")[0]).resolve() for t in _links(ROOT / "README.md")}
    unlisted = [p.name for p in PAGES[1:] if p.resolve() not in readme]
    assert not unlisted, f"docs the README does not list: {unlisted}"
    unused = [str(p.relative_to(ROOT)) for p in sorted((ROOT / "docs" / "img").rglob("*.png"))
              if p.resolve() not in linked]
    assert not unused, f"images no page shows: {unused}"


def _commands():
    """(page, command) for every line of every ```sh block, comments stripped."""
    for page in PAGES:
        for block in re.findall(r"```sh\n(.*?)```", page.read_text(encoding="utf-8"), re.S):
            for line in block.splitlines():
                if line.strip() and not line.startswith("    " * 3):  # comment continuations
                    command = re.sub(r"\s+#.*$", "", line).strip()
                    if command and not command.startswith("#"):
                        yield page.relative_to(ROOT), command


def test_every_shell_command_is_listed():
    unknown = [f"{page}: {cmd}" for page, cmd in _commands()
               if cmd not in RUN | RUN_BLENDER | set(RUN_GRADING) and not any(re.match(p, cmd)
                                                           for p, _ in NOT_RUN)]
    assert not unknown, "commands neither run nor listed as not run:\n" + "\n".join(unknown)
    shown = {cmd for _, cmd in _commands()}
    every = RUN | RUN_BLENDER | set(RUN_GRADING)
    assert every <= shown, every - shown   # no stale entries


def _run(command, cwd, extra=()):
    argv = command.split() + list(extra)
    if argv[0] == "blender-phong":
        argv[0] = console_script()
    elif argv[0] == "python":
        argv[0] = sys.executable
    proc = subprocess.run(argv, cwd=cwd, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, (command, proc.stdout[-2000:], proc.stderr[-2000:])
    return proc


def test_build_extension_command(tmp_path):
    # as written, except that the zip goes to a temporary folder, not the checkout's dist/
    proc = _run("python -m tools.build_extension", ROOT, ["--output-dir", str(tmp_path)])
    (zip_path,) = tmp_path.glob("phong_study-*.zip")
    assert zip_path.name in proc.stdout + proc.stderr


def test_evaluate_command(tmp_path):
    from blender_phong import demo

    (tmp_path / "out" / "e").mkdir(parents=True)
    demo.build("ellipsoid", (64, 48)).save(tmp_path / "out" / "e" / "scene.json")
    _run("blender-phong evaluate out/e/scene.json -o out/e/reference.exr", tmp_path)
    assert (tmp_path / "out" / "e" / "reference.exr").stat().st_size > 0


def test_grading_commands(tmp_path):
    """README's grading tutorial as written: hand out, grade one image, explain a pixel, grade
    a folder of submissions."""
    handout, grade, explain, grade_class = RUN_GRADING
    _run(handout, tmp_path)
    shutil.copy(tmp_path / "hw1-instructor" / "reference.png", tmp_path / "alice.png")
    assert _run(grade, tmp_path).stdout.startswith("PASS: ")
    trace = _run(explain, tmp_path).stdout
    assert trace.startswith("pixel x=320 y=240") and "matched nearest hit" in trace, trace
    (tmp_path / "submissions").mkdir()
    for student in ("alice", "bob"):
        shutil.copy(tmp_path / "alice.png", tmp_path / "submissions" / f"{student}.png")
    _run(grade_class, tmp_path)
    assert (tmp_path / "report" / "index.html").is_file()
    rows = (tmp_path / "report" / "grades.csv").read_text().splitlines()[1:]
    assert [r.split(",")[:2] for r in rows] == [["alice", "PASS"], ["bob", "PASS"]]


@pytest.mark.slow
@pytest.mark.blender
def test_headless_study_commands(tmp_path):
    """README's headless study: the OSL render and its verify, whose output README quotes."""
    render, verify = sorted(RUN_BLENDER, key=lambda c: "verify" in c)
    _run(render, tmp_path)
    proc = _run(verify, tmp_path)
    lines = proc.stdout.splitlines()
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert lines[0].startswith("PASS: ")
    # README quotes the run of its own venv (.venv311, bpy 4.5) exactly; bpy 5.x renders the
    # same verdict with a slightly different largest error, which alone may differ there
    if importlib.metadata.version("bpy").startswith("4.5."):
        assert lines[0] in readme, lines[0]
    else:
        def masked(text):
            return re.sub(r"max abs [0-9.e+-]+", "max abs …", text)
        assert masked(lines[0]) in masked(readme), lines[0]
    assert lines[1].strip().startswith("AOV ambient/diffuse/specular: black") and \
        lines[1].strip() in readme
    shutil.rmtree(tmp_path / "out")


#: Where code points into the docs: a page of docs/, with an anchor or not, in a comment or
#: docstring (the links that replaced pointers to issue numbers).
CODE_LINK = re.compile(r"\bdocs/([\w-]+\.md)(#[\w-]+)?")


def test_links_from_the_code_into_the_docs_resolve():
    sources = [p for top in ("blender_phong", "phong_cli", "addon", "phong_bench", "tests",
                             "tools", "benchmarks", "demo_scenes")
               for p in sorted((ROOT / top).rglob("*.py"))]
    checked, broken = 0, []
    for path in sources:
        for m in CODE_LINK.finditer(path.read_text(encoding="utf-8")):
            page = ROOT / "docs" / m[1]
            checked += 1
            if not page.is_file() or (m[2] and m[2][1:] not in _anchors(page)):
                broken.append(f"{path.relative_to(ROOT)}: {m[0]}")
    assert checked > 50 and broken == []
