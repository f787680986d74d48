"""Collect the hard cases' measured figures during a test run, write them as JSON and print the
counts at the end (a pytest plugin object registered at run time by the tests' fixture).

The JSON (``out/test/hard_cases_<python version>.json``) is what ``make_doc`` turns into the
table of docs/hard-cases.md, so the doc's figures are measured, never typed.
"""

from __future__ import annotations

import json
import platform
from pathlib import Path

OUT = Path(__file__).resolve().parents[2] / "out" / "test"


class HardCaseReport:
    """Results by kind: 'evaluator' rows (case, mode, reference diff) and 'blender' rows
    (case, engine, backend, mode, max_abs, passed, ...)."""

    def __init__(self):
        self.rows = {"evaluator": [], "blender": [], "determinism": []}
        self.blender_version = None

    def add(self, kind, row):
        self.rows[kind].append(row)

    def counts(self):
        ev = self.rows["evaluator"]
        bl = self.rows["blender"]
        return {
            "evaluator_passed": sum(r["passed"] for r in ev), "evaluator_total": len(ev),
            "blender_passed": sum(r["passed"] for r in bl), "blender_total": len(bl),
            "cases": len({r["case"] for r in ev} | {r["case"] for r in bl}),
        }

    def path(self):
        return OUT / f"hard_cases_{platform.python_version_tuple()[0]}." \
                     f"{platform.python_version_tuple()[1]}.json"

    def write(self):
        if not any(self.rows.values()):
            return None
        OUT.mkdir(parents=True, exist_ok=True)
        path = self.path()
        doc = {"python": platform.python_version(), "blender_version": self.blender_version,
               "counts": self.counts(), **self.rows}
        path.write_text(json.dumps(doc, indent=1, default=float) + "\n")
        return path

    # -- pytest hook -----------------------------------------------------------------------------
    def pytest_terminal_summary(self, terminalreporter):
        path = self.write()
        if path is None:
            return
        c = self.counts()
        terminalreporter.write_line(
            f"hard cases: {c['cases']} cases; evaluator {c['evaluator_passed']}/"
            f"{c['evaluator_total']} case × mode × backend passed; Blender "
            f"{c['blender_passed']}/{c['blender_total']} case × variant × engine passed "
            f"({self.blender_version or 'no Blender run'}); figures in {path}")


_REPORT = HardCaseReport()


def get(config):
    """The run's report, registered once as a plugin so its terminal summary runs."""
    if not config.pluginmanager.is_registered(_REPORT):
        config.pluginmanager.register(_REPORT, "phong-hard-cases-report")
    return _REPORT
