"""What one bench run does: the sweep's defaults, the command line and the :class:`Plan` built
from it.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from pathlib import Path

from blender_phong import variants
from blender_phong.arguments import Parser, nonnegative_float, positive_int

PROG = "blender-phong bench"

#: Icosphere subdivisions of the full sweep: 20, 80, 320, 1280, 5120, 20480, 81920 triangles.
LEVELS = (0, 1, 2, 3, 4, 5, 6)
QUICK_LEVELS = (1, 3, 5)
MODES = variants.MODE_NAMES
EXPONENTS = (8.0, 256.0)
#: Blender configurations: (backend, engine). The evaluator is the configuration "evaluator".
CONFIGS = variants.CONFIGS
QUICK_CONFIGS = (("nodes", "cycles"),)
RESOLUTION = 512
QUICK_RESOLUTION = 128
REPEATS = 3
QUICK_REPEATS = 2
#: The sphere level of the default-settings row: 20 480 triangles, as in the add-on issue's
#: measurement.
DEFAULT_ROW_LEVEL = 5
#: The GI box renders smaller than the sweep: path tracing it at default samples takes minutes.
GI_RESOLUTION = 256
QUICK_GI_RESOLUTION = 64
#: Quick runs cap the path tracer's samples so the whole run stays under two minutes.
QUICK_GI_SAMPLES = 32
QUICK_DEFAULT_SAMPLES = 64
#: Every configuration's name, in the order tables and plots show them.
CONFIG_NAMES = ("evaluator",) + tuple(f"{b}/{e}" for b, e in CONFIGS)


class BenchError(Exception):
    """Bad input or a failed stage; the message says what and what to do."""


@dataclass
class Plan:
    """What one bench run does; built from the command line by :func:`make_plan`."""

    out: Path
    levels: tuple
    modes: tuple
    exponents: tuple
    configs: tuple
    resolution: int
    repeats: int
    gi_resolution: int
    gi_samples: int | None
    default_samples: int | None
    quick: bool
    extras: bool
    blender: bool
    progress: bool | None
    replot: bool = False
    reuse: bool = False
    command: str = ""
    timeout: float = 6 * 3600.0
    notes: list = field(default_factory=list)


def _level(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number 0..7, got {text!r}") from None
    if not 0 <= value <= 7:
        raise argparse.ArgumentTypeError(f"icosphere level: expected 0..7 (20 to 327 680 "
                                         f"triangles), got {value}")
    return value


def _config(text):
    backend, _, engine = text.lower().partition("/")
    if (backend, engine) not in CONFIGS:
        names = ", ".join(f"{b}/{e}" for b, e in CONFIGS)
        raise argparse.ArgumentTypeError(f"unknown configuration {text!r}: choose from {names}")
    return (backend, engine)


def build_parser():
    p = Parser(prog=PROG, description="The accuracy-versus-time study: error against the exact "
               "sphere and render time of flat, Gouraud and per-pixel Phong shading over "
               "tessellation levels, backends and engines (docs/accuracy-vs-time.md).")
    p.add_argument("-o", "--output", default="out/bench", metavar="DIR",
                   help="output folder (default: out/bench)")
    p.add_argument("--quick", action="store_true",
                   help=f"small subset (levels {', '.join(map(str, QUICK_LEVELS))}, nodes/cycles, "
                        f"{QUICK_RESOLUTION}², {QUICK_REPEATS} repeats): under two minutes")
    p.add_argument("--resolution", type=positive_int, metavar="N",
                   help=f"image width and height in pixels (default {RESOLUTION}, quick "
                        f"{QUICK_RESOLUTION})")
    p.add_argument("--repeats", type=positive_int, metavar="N",
                   help=f"timed renders per cell after the warm-up; the median is reported "
                        f"(default {REPEATS}, quick {QUICK_REPEATS})")
    p.add_argument("--levels", type=_level, nargs="+", metavar="S",
                   help="icosphere subdivisions (20·4^S triangles; default 0 1 2 3 4 5 6)")
    p.add_argument("--exponents", type=nonnegative_float, nargs="+", metavar="P",
                   help="Phong exponents (default 8 256)")
    p.add_argument("--modes", nargs="+", choices=MODES, help="shading modes (default all)")
    p.add_argument("--configs", type=_config, nargs="+", metavar="BACKEND/ENGINE",
                   help="Blender configurations (default nodes/cycles osl/cycles nodes/eevee)")
    p.add_argument("--no-blender", action="store_true",
                   help="evaluator and ground truth only: no Blender renders, no extra rows")
    p.add_argument("--reuse-renders", action="store_true",
                   help="resume: reuse the renders and timings an earlier run left in -o DIR "
                        "(its work/ folder), render only the cells missing or failed there, "
                        "then evaluate everything")
    p.add_argument("--replot", action="store_true",
                   help="no new measurements: rewrite table.md, the plots and the checks from "
                        "the cells.json and summary.json an earlier run left in -o DIR")
    p.add_argument("--no-extras", action="store_true",
                   help="skip the default-settings and global-illumination rows")
    p.add_argument("--gi-resolution", type=positive_int, metavar="N",
                   help=f"resolution of the box renders (default {GI_RESOLUTION}, quick "
                        f"{QUICK_GI_RESOLUTION})")
    p.add_argument("--gi-samples", type=positive_int, metavar="N",
                   help="path-tracing samples of the GI reference (default: Blender's default, "
                        f"quick {QUICK_GI_SAMPLES})")
    bar = p.add_mutually_exclusive_group()
    bar.add_argument("--progress", dest="progress", action="store_true", default=None,
                     help="always show the progress bar (default: only on a terminal)")
    bar.add_argument("--no-progress", dest="progress", action="store_false",
                     help="never show the progress bar")
    return p


def make_plan(argv):
    args = build_parser().parse_args(argv)
    q = args.quick
    plan = Plan(
        out=Path(args.output),
        levels=tuple(dict.fromkeys(args.levels or (QUICK_LEVELS if q else LEVELS))),
        modes=tuple(dict.fromkeys(args.modes or MODES)),
        exponents=tuple(dict.fromkeys(args.exponents or EXPONENTS)),
        configs=tuple(dict.fromkeys(args.configs or (QUICK_CONFIGS if q else CONFIGS))),
        resolution=args.resolution or (QUICK_RESOLUTION if q else RESOLUTION),
        repeats=args.repeats or (QUICK_REPEATS if q else REPEATS),
        gi_resolution=args.gi_resolution or (QUICK_GI_RESOLUTION if q else GI_RESOLUTION),
        gi_samples=args.gi_samples or (QUICK_GI_SAMPLES if q else None),
        default_samples=QUICK_DEFAULT_SAMPLES if q else None,
        quick=q, extras=not (args.no_extras or args.no_blender), blender=not args.no_blender,
        progress=args.progress, replot=args.replot, reuse=args.reuse_renders,
        command=" ".join(["blender-phong", "bench"] + list(argv)),
    )
    if q:
        plan.notes.append(f"quick run: the default-settings row is capped at "
                          f"{QUICK_DEFAULT_SAMPLES} samples and the GI reference at "
                          f"{plan.gi_samples}, so their times are not Blender's defaults")
    return plan

