"""What a bench run leaves behind: cells.csv, cells.json, summary.json, table.md (the slide
pivot, the equal-error table, the extra rows and one row per cell), and the lines it prints.
"""

from __future__ import annotations

import csv
import json
import statistics
import sys

from .plan import CONFIG_NAMES, MODES
from .plots import write_plots

CSV_FIELDS = ("config", "backend", "engine", "mode", "exponent", "level", "triangles",
              "resolution", "rmse", "max", "share_off", "pixels", "silhouette_px",
              "render_s", "render_cpu_s", "loadavg_1min", "build_s", "sync_s",
              "first_render_s", "cycles_sync_s",
              "cycles_render_s", "evaluator_s", "evaluations", "vs_evaluator_max", "error")


def write_csv(path, rows):
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=CSV_FIELDS, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in CSV_FIELDS})


def _fmt(x, kind):
    if x is None:
        return "–"
    if kind == "err":
        return f"{x:.2e}"
    if kind == "pct":
        return f"{100 * x:.1f} %"
    if kind == "ms":
        return f"{1000 * x:.0f}" if x >= 0.0995 else f"{1000 * x:.1f}"
    if kind == "s":
        return f"{x:.1f}"
    return str(x)


def pivot_markdown(rows, config):
    """The slide version: one line per (mode, triangles) with the error at every exponent (of
    ``config``'s renders) and the time per image of every configuration (median over exponents)."""
    exps = sorted({r["exponent"] for r in rows})
    configs = [c for c in CONFIG_NAMES if any(r["config"] == c for r in rows)]
    head = (["mode", "triangles"] + [f"RMSE p={p:g}" for p in exps]
            + [f"> 1/255 p={p:g}" for p in exps] + [f"{c} ms" for c in configs])
    out = ["| " + " | ".join(head) + " |", "|---|" + "---:|" * (len(head) - 1)]
    keys = sorted({(MODES.index(r["mode"]), r["triangles"]) for r in rows})
    for mi, tris in keys:
        mode = MODES[mi]

        def cell(c, p=None, mode=mode, tris=tris):
            return [r for r in rows if r["config"] == c and r["mode"] == mode
                    and r["triangles"] == tris and (p is None or r["exponent"] == p)]
        errs = [_fmt(x[0].get("rmse"), "err") if (x := cell(config, p)) else "–" for p in exps]
        offs = [_fmt(x[0].get("share_off"), "pct") if (x := cell(config, p)) else "–"
                for p in exps]
        times = []
        for c in configs:
            ts = [r["render_s"] for r in cell(c) if r.get("render_s")]
            times.append(_fmt(statistics.median(ts), "ms") if ts else "–")
        out.append(f"| {mode} | {tris:,} | " + " | ".join(errs + offs + times) + " |")
    return out + [""]


def markdown_table(rows, summary):
    """The whole result as Markdown: the pivot, the equal-error table, the extra rows, then
    one row per cell."""
    config = summary.get("checked_config", "nodes/cycles")
    out = [f"Errors of {config} renders against the analytic sphere; times per image "
           f"(render median, or the evaluator's), median over the exponents.", ""]
    out += pivot_markdown(rows, config)
    out += equal_error_markdown(summary.get("equal_error") or [])
    out += extras_markdown(summary)
    out += ["| config | mode | p | triangles | RMSE | max | > 1/255 | render ms | build ms "
           "| sync ms | warm-up s | evaluator ms | evaluations | vs evaluator |",
           "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        out.append(
            f"| {r['config']} | {r['mode']} | {r['exponent']:g} | {r['triangles']} | "
            f"{_fmt(r.get('rmse'), 'err')} | {_fmt(r.get('max'), 'err')} | "
            f"{_fmt(r.get('share_off'), 'pct')} | {_fmt(r.get('render_s'), 'ms')} | "
            f"{_fmt(r.get('build_s'), 'ms')} | {_fmt(r.get('sync_s'), 'ms')} | "
            f"{_fmt(r.get('first_render_s'), 's')} | {_fmt(r.get('evaluator_s'), 'ms')} | "
            f"{r['evaluations']} | {_fmt(r.get('vs_evaluator_max'), 'err')} |")
    return "\n".join(out) + "\n"


def _cpu(x):
    return "–" if x is None else f"{x:.3g}"


def extras_markdown(summary):
    ex = summary.get("extras") or {}
    out = []
    if ex.get("default"):
        out += ["| extra row | p | triangles | resolution | samples | denoiser | bounces | "
                "render s | study render s | study / default | CPU s: default, study |",
                "|---|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|"]
        for d in ex["default"]:
            if "error" in d:
                out.append(f"| Blender defaults (failed: {d['error']}) | {d['exponent']:g} "
                           "| | | | | | | | |")
                continue
            out.append(f"| Blender defaults, Principled BSDF | {d['exponent']:g} | "
                       f"{d['triangles']} | {d['resolution']}² | {d['default_samples']} | "
                       f"{'on' if d['default_denoise'] else 'off'} | "
                       f"{d['default_max_bounces']} | {d['default_render_s']:.2f} | "
                       f"{d['study_render_s']:.3f} | {d['ratio_study_over_default']:.2g} "
                       f"(1/{1 / d['ratio_study_over_default']:,.0f}) | "
                       f"{_cpu(d.get('default_render_cpu_s'))}, "
                       f"{_cpu(d.get('study_render_cpu_s'))} |")
        out.append("")
    g = ex.get("gi")
    if g:
        if "error" in g:
            out.append(f"GI reference failed: {g['error']}")
        else:
            out += ["| box with coloured walls | resolution | samples | bounces | render s | "
                    "CPU s | colour bleeding on white |",
                    "|---|---:|---:|---:|---:|---:|---:|",
                    f"| path-traced GI (Blender defaults) | {g['resolution']}² | "
                    f"{g['gi_samples']} | {g['gi_max_bounces']} | {g['gi_render_s']:.2f} | "
                    f"{_cpu(g.get('gi_render_cpu_s'))} | {g['bleeding_gi']:.3f} |",
                    f"| study, Phong, local only | {g['resolution']}² | 1 | 0 | "
                    f"{g['local_render_s']:.3f} | {_cpu(g.get('local_render_cpu_s'))} | "
                    f"{g['bleeding_local']:.3f} |",
                    "",
                    f"local / GI render time: {g['ratio_local_over_gi']:.2g} (the path "
                    f"tracer takes {1 / g['ratio_local_over_gi']:,.0f}× as long)"]
        out.append("")
    return out


def equal_error_markdown(entries):
    if not entries:
        return []
    out = ["| p | Phong: triangles | Phong RMSE | Phong render ms | Gouraud needs triangles "
           "(× Phong) | Gouraud render ms | flat needs triangles (× Phong) | flat render ms |",
           "|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for e in entries:
        def need(mode, e=e):
            t = e[f"{mode}_triangles"]
            if t is None:
                return f"> {e['largest_triangles']:,} (not reached)", "–"
            return (f"{t:,.0f} (× {e[f'{mode}_over_phong_triangles']:.0f})",
                    _fmt(e[f"{mode}_render_s"], "ms"))
        g, f = need("gouraud"), need("flat")
        out.append(f"| {e['exponent']:g} | {e['phong_triangles']:,} | {e['phong_rmse']:.2e} | "
                   f"{_fmt(e['phong_render_s'], 'ms')} | {g[0]} | {g[1]} | {f[0]} | {f[1]} |")
    return out + [""]


def write_outputs(plan, rows, summary):
    folder = plan.out
    write_csv(folder / "cells.csv", rows)
    with open(folder / "cells.json", "w", encoding="utf-8") as f:
        json.dump(rows, f, indent=1)
    (folder / "table.md").write_text(markdown_table(rows, summary), encoding="utf-8")
    plots = write_plots(folder, rows, plan)
    summary["plots"] = [str(p) for p in plots]
    if not plots:
        summary["notes"].append("no plots: matplotlib is not installed "
                                "(`pip install -e .[plots]`)")
    with open(folder / "summary.json", "w", encoding="utf-8") as f:
        json.dump(summary, f, indent=1)


def print_summary(rows, summary, stream=sys.stdout):
    ex = summary.get("extras") or {}
    for d in ex.get("default", []):
        if "error" not in d:
            print(f"study render / default render (p={d['exponent']:g}, {d['triangles']} "
                  f"triangles, {d['resolution']}²): {d['study_render_s']:.3f} s / "
                  f"{d['default_render_s']:.2f} s = {d['ratio_study_over_default']:.2g} "
                  f"(1/{1 / d['ratio_study_over_default']:,.0f})",
                  file=stream)
    g = ex.get("gi")
    if g and "error" not in g:
        print(f"local study / path-traced GI (box, {g['resolution']}²): "
              f"{g['local_render_s']:.3f} s / {g['gi_render_s']:.2f} s = "
              f"{g['ratio_local_over_gi']:.2g} (1/{1 / g['ratio_local_over_gi']:,.0f}); "
              f"colour bleeding on white "
              f"{g['bleeding_local']:.3f} vs {g['bleeding_gi']:.3f}", file=stream)
    failed = [r for r in rows if r.get("error")]
    for r in failed:
        print(f"cell failed: {r['config']} {r['mode']} p={r['exponent']:g} "
              f"{r['triangles']} triangles: {r['error']}", file=stream)
    for claim, v in summary["sanity"].items():
        print(f"{'ok  ' if v['ok'] else 'NOT '} {claim}" + (f": {v['detail']}"
                                                          if v["detail"] else ""), file=stream)
    for note in summary["notes"]:
        print(f"note: {note}", file=stream)
    print(f"wrote {len(rows)} cells to {summary['out']} in {summary['wall_s']:.0f} s",
          file=stream)

