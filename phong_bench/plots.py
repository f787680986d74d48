"""The bench's plots (with matplotlib, the ``plots`` extra): error against time with each
mode's Pareto front, error against tessellation, render time against tessellation.
"""

from __future__ import annotations

import math

from .plan import CONFIG_NAMES


def _front(points):
    """Pareto front of (time, error) points: sorted by time, each with a lower error than
    every faster point."""
    best, front = math.inf, []
    for t, e in sorted(points):
        if e < best:
            front.append((t, e))
            best = e
    return front


MODE_COLOURS = {"flat": "tab:orange", "gouraud": "tab:green", "phong": "tab:blue"}
CONFIG_MARKERS = dict(zip(CONFIG_NAMES, ("x", "o", "s", "^")))


def write_plots(folder, rows, plan):
    """The three plots as PNGs; returns their paths (none without matplotlib)."""
    try:
        import matplotlib
    except ImportError:
        return []
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if r.get("rmse") and r.get("render_s")]
    configs = [c for c in CONFIG_NAMES if any(r["config"] == c for r in ok)]
    paths = []
    ne = len(plan.exponents)

    fig, axes = plt.subplots(1, ne, figsize=(6.2 * ne, 4.8), squeeze=False)
    for ax, p in zip(axes[0], plan.exponents):
        for mode in plan.modes:
            pts = [(r["render_s"], r["rmse"], r["config"]) for r in ok
                   if r["mode"] == mode and r["exponent"] == p]
            for c in configs:
                mine = [(t, e) for t, e, cc in pts if cc == c]
                if mine:
                    ax.scatter(*zip(*mine), color=MODE_COLOURS[mode], marker=CONFIG_MARKERS[c],
                               s=22, alpha=0.75)
            front = _front([(t, e) for t, e, _ in pts])
            if front:
                ax.step(*zip(*front), where="post", color=MODE_COLOURS[mode], lw=1.6,
                        label=f"{mode} (Pareto front)")
        for c in configs:
            ax.scatter([], [], color="grey", marker=CONFIG_MARKERS[c], label=c)
        ax.set(xscale="log", yscale="log", xlabel="time per image (s): render median, or "
               "evaluator", ylabel="RMSE vs analytic sphere", title=f"p = {p:g}")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"Error vs time per shading mode, {plan.resolution}²")
    fig.tight_layout()
    paths.append(_save(fig, folder / "pareto.png", plt))

    fig, axes = plt.subplots(1, ne, figsize=(6.2 * ne, 4.8), squeeze=False)
    main = "nodes/cycles" if "nodes/cycles" in configs else configs[0] if configs else None
    for ax, p in zip(axes[0], plan.exponents):
        for mode in plan.modes:
            for c, style in ((main, "-"), ("evaluator", ":")):
                pts = sorted((r["triangles"], r["rmse"]) for r in ok if r["config"] == c
                             and r["mode"] == mode and r["exponent"] == p)
                if pts and (c != "evaluator" or main != "evaluator"):
                    ax.plot(*zip(*pts), style, marker="o", ms=3.5, color=MODE_COLOURS[mode],
                            label=f"{mode} ({c})")
        ax.set(xscale="log", yscale="log", xlabel="triangles", ylabel="RMSE vs analytic sphere",
               title=f"p = {p:g}")
        ax.grid(True, which="both", alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    fig.suptitle(f"Error vs tessellation, {plan.resolution}²")
    fig.tight_layout()
    paths.append(_save(fig, folder / "error_vs_triangles.png", plt))

    fig, axes = plt.subplots(1, len(configs) or 1, figsize=(4.6 * max(len(configs), 1), 4.4),
                             squeeze=False, sharey=True)
    for ax, c in zip(axes[0], configs):
        for mode in plan.modes:
            for p, style in zip(plan.exponents, ("-", "--", ":", "-.")):
                pts = sorted((r["triangles"], r["render_s"]) for r in ok if r["config"] == c
                             and r["mode"] == mode and r["exponent"] == p)
                if pts:
                    ax.plot(*zip(*pts), style, marker="o", ms=3.5, color=MODE_COLOURS[mode],
                            label=f"{mode}, p = {p:g}")
        ax.set(xscale="log", yscale="log", xlabel="triangles", title=c)
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].set_ylabel("time per image (s)")
    axes[0][0].legend(fontsize=7)
    fig.suptitle(f"Render time vs tessellation (median of {plan.repeats} after a warm-up), "
                 f"{plan.resolution}²")
    fig.tight_layout()
    paths.append(_save(fig, folder / "time_vs_triangles.png", plt))
    return paths


def _save(fig, path, plt):
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path

