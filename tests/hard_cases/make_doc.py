"""Write docs/hard-cases.md from the catalogue and the JSON a test run wrote.

    python tests/hard_cases/make_doc.py out/test/hard_cases_3.11.json \
        [out/test/hard_cases_3.13.json]

Every figure in the doc's tables comes from those files (``report.HardCaseReport``), so the doc
says what was measured, on which Blender, and nothing else.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hard_cases import catalogue  # noqa: E402

DOC = Path(__file__).resolve().parents[2] / "docs" / "hard-cases.md"
VARIANTS = [(e, b, m) for e, bs in (("cycles", ("NODES", "OSL")), ("eevee", ("NODES",)))
            for b in bs for m in ("FLAT", "GOURAUD", "PHONG")]


def _cell(row):
    if row is None:
        return "–"
    if row.get("error"):
        return "error"
    mark = "" if row["passed"] else (" ✗ known" if row.get("known") else " ✗")
    return f"{row['max_abs']:.1e}{mark}"


def render(runs):
    lines = ["# Hard cases", "",
             "Each case is built once, in `tests/hard_cases/catalogue.py` (a pure "
             "`blender_phong.Scene`; the Blender side builds the same scene in bpy, or from "
             "polygons where the case is about Blender's own processing). "
             "`tests/test_hard_cases.py` checks the evaluator on every case × mode: no NaN/inf, "
             "every term within Σ c_l k, the case's right answer, and agreement within 1e-9 with "
             "an independent `numpy.longdouble` ray caster and formula "
             "(`tests/hard_cases/reference.py`) on ~280 sampled pixels. "
             "`tests/blender/test_hard_cases_blender.py` renders every case in the six variants "
             "on Cycles and the node variants on EEVEE for the subset marked E, and judges "
             "every pixel against the evaluator's candidates on the exported scene files "
             "(docs/verdict.md; tolerance: Cycles 1e-4, EEVEE 2e-3, or the case's documented "
             "bound; no pixel excused).",
             "", "Regenerate after a run: `python tests/hard_cases/make_doc.py "
             "out/test/hard_cases_3.11.json out/test/hard_cases_3.13.json`.", "",
             "## The cases", "",
             "| case | stresses | right answer | bound |", "|---|---|---|---|"]
    for c in catalogue.CASES:
        bound = "; ".join(f"{e} {t:g}: {why}" for e, (t, why) in c.bounds.items()) or "default"
        name = f"`{c.name}`{' (E)' if c.eevee else ''}: {c.title}"
        lines.append(f"| {name} | {c.stresses} | {c.answer} | {bound} |")
    for doc in runs:
        counts = doc["counts"]
        version = doc.get("blender_version") or "not run"
        known = sorted({r["known"] for r in doc["blender"] if r.get("known")})
        # the key names only the marks this run's table can hold
        key = "✗: failed; known: a listed add-on defect, below" if known else "✗: failed"
        lines += ["", f"## Measured: Python {doc['python']}, Blender {version}", "",
                  f"Evaluator: {counts['evaluator_passed']}/{counts['evaluator_total']} case × "
                  f"mode{' × backend' * _by_backend(doc)} passed. Blender: "
                  f"{counts['blender_passed']}/{counts['blender_total']} "
                  "case × variant × engine passed. Cells: max abs error over every object "
                  f"pixel, each to its best candidate ({key}).", ""]
        ev = {}                     # (case, mode) → its rows, one per backend
        for r in doc["evaluator"]:
            ev.setdefault((r["case"], r["mode"]), []).append(r)
        bl = {(r["case"], r["engine"], r["backend"], r["mode"]): r for r in doc["blender"]}
        head = ["case", "evaluator vs longdouble (max over modes)"] + \
            [f"{e} {b.lower()} {m.lower()}" for e, b, m in VARIANTS]
        lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for c in catalogue.CASES:
            diffs = [d for m in catalogue.MODES for d in ev.get((c.name, m), [None])]
            ok = all(d is not None and d["passed"] for d in diffs)
            worst = max((d.get("reference_max_diff", 0.0) for d in diffs if d), default=0.0)
            cells = [f"`{c.name}`", f"{worst:.1e}" + ("" if ok else " ✗")]
            cells += [_cell(bl.get((c.name, e, b, m))) for e, b, m in VARIANTS]
            lines.append("| " + " | ".join(cells) + " |")
        det = doc.get("determinism") or []
        if det:
            lines += ["", "Determinism: two identical study renders "
                      f"({det[0]['case']}, {det[0]['variant']}) were "
                      f"{'bitwise identical' if det[0]['identical'] else 'DIFFERENT'} in every "
                      f"layer ({', '.join(det[0]['layers'])})."]
        if known:
            lines += ["", "### Known failures (add-on defects, measured)", ""]
            lines += [f"- {k}" for k in known]
    return "\n".join(lines) + "\n"


def _by_backend(doc):
    """The run's evaluator rows name their backend (numpy and numba, each case × mode)."""
    return any("backend" in r for r in doc["evaluator"])


def main(argv):
    runs = [json.loads(Path(p).read_text()) for p in argv if Path(p).exists()]
    DOC.write_text(render(runs))
    print(f"wrote {DOC} from {len(runs)} run(s)")


if __name__ == "__main__":
    main(sys.argv[1:])
