"""``twinlift robustness``: the vehicle knobs one at a time, their curves and thresholds (the
library: :mod:`twinlift.analysis.robustness`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from twinlift.analysis.robustness import KNOBS, robustness_study, write_robustness
from twinlift.cli.argtypes import positive_float
from twinlift.cli.common import (
    EXIT_BAD_INPUT,
    EXIT_OK,
    add_force_option,
    add_pdf_option,
    figure_formats,
    refuse_overwrite,
    scenario_of,
)
from twinlift.errors import ScenarioError


def add_robustness_parser(subparsers) -> argparse.ArgumentParser:
    """Add ``twinlift robustness SCENARIO.toml | --preset NAME [--knobs LIST] [--points N]
    [--seeds N] [--out DIR]``."""
    p = subparsers.add_parser(
        "robustness", help="tracking error and convergence limits of motor lag, delay, control "
                           "rate, thrust limit and noise",
        description="Vary one vehicle knob at a time around the scenario: the tracking error "
                    "against the knob (batches) and, by bisection, the hardest value at which "
                    "the closed loop still converges (docs/robustness.md).")
    p.add_argument("scenario", nargs="?", type=Path, help="scenario TOML file")
    p.add_argument("--preset", help="use a preset instead of a file")
    p.add_argument("--knobs", default=",".join(KNOBS),
                   help=f"comma-separated knobs (default: all of {', '.join(KNOBS)})")
    p.add_argument("--points", type=int, default=9, help="grid points per knob (>= 3)")
    p.add_argument("--seeds", type=int, default=3,
                   help="measurement-noise seeds 0 .. N-1 (the thresholds' spread)")
    p.add_argument("--rel-tol", type=float, default=0.01,
                   help="relative width at which a threshold's bisection stops")
    p.add_argument("--integrator", choices=("euler", "rk4-zoh"),
                   help="time integrator (the vehicle holds its inputs over each step)")
    p.add_argument("--duration", type=positive_float, help="final time, s")
    p.add_argument("--estimator", choices=("none", "kalman"),
                   help="the estimator between the measurement and the law (default: the "
                        "scenario's [estimator])")
    p.add_argument("--threads", type=int, default=None, help="Numba threads (default: all)")
    p.add_argument("--out", type=Path, default=Path("out/robustness"), help="output folder")
    add_pdf_option(p)
    add_force_option(p)
    p.set_defaults(handler=cmd_robustness)
    return p


def _print_study(study: dict, out: Path) -> None:
    print("robustness: one knob at a time (threshold = the hardest value that converges)")
    print(f"  {'knob':<27} {'threshold':>11}  {'spread':>9}  {'runs':>5}  {'time (s)':>8}")
    for name, r in study.items():
        word = "max" if r.harder == "larger" else "min"
        t = r.threshold
        open_end = any(b[1] is None for b in r.brackets)
        text = "none" if t is None else f"{'>= ' if open_end else ''}{t:.4g}"
        spread = "-" if r.spread is None else f"{r.spread:.2g}"
        print(f"  {name + ' (' + word + ')':<27} {text:>11}  {spread:>9}  {r.runs:>5}  "
              f"{r.elapsed_s:>8.1f}")
        if name == "thrust_max" and t is not None:
            print(f"  {'':<27} = {t / r.extra['hover_thrust_N']:.3g} x the hover thrust "
                  f"{r.extra['hover_thrust_N']:.3g} N")
    print(f"  robustness.json, robustness.csv and the figure in {out}/")


def cmd_robustness(args) -> int:
    """Run ``twinlift robustness``: 0 when the study was written, 2 on bad input."""
    try:
        scenario = scenario_of(args)
        changes = {f"solver.{name}": value for name, value in (
            ("integrator", args.integrator), ("duration", args.duration)) if value is not None}
        if args.estimator is not None:
            changes["estimator.kind"] = args.estimator
        if changes:
            scenario = scenario.replace(changes)
        refuse_overwrite("robustness", args.out, "robustness.json", getattr(args, "force", False))
        knobs = tuple(k.strip() for k in str(args.knobs).split(",") if k.strip())
        if args.seeds < 1:
            raise ScenarioError(f"seeds = {args.seeds}: need at least 1", field="seeds")
        study = robustness_study(scenario, knobs, points=args.points,
                                 seeds=range(args.seeds), rel_tol=args.rel_tol,
                                 threads=args.threads)
    except ScenarioError as exc:
        print(f"twinlift: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    write_robustness(study, scenario, args.out, figure_formats(args.pdf))
    _print_study(study, args.out)
    return EXIT_OK
