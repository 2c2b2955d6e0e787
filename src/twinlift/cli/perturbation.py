"""``twinlift perturbation``: the elastic -> reduced convergence study (Proposition 4.3, E27;
the library: :mod:`twinlift.analysis.perturbation`)."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from twinlift.analysis.perturbation import (
    DEFAULT_DURATION,
    DEFAULT_EPS,
    DEFAULT_KBAR,
    run_perturbation_study,
    summary_table,
    write_perturbation,
)
from twinlift.cli.argtypes import nonnegative_float, positive_float
from twinlift.cli.common import (
    EXIT_BAD_INPUT,
    EXIT_FAILED_RUN,
    EXIT_OK,
    add_force_option,
    refuse_overwrite,
)
from twinlift.errors import ScenarioError


def eps_list(text: str) -> list[float]:
    """``--eps``: comma-separated finite numbers > 0 (blanks ignored), at least one."""
    try:
        values = [float(v) for v in text.replace(" ", "").split(",") if v]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r}: give comma-separated numbers, e.g. 0.1,0.05,0.025") from None
    if not values or not all(math.isfinite(v) and v > 0 for v in values):
        raise argparse.ArgumentTypeError(f"{text!r}: every eps must be a finite number > 0")
    return values


def add_perturbation_parser(subparsers) -> argparse.ArgumentParser:
    """Add ``twinlift perturbation [--eps LIST] [--kbar K] [--cbar C]
    [--start static|unstretched] [--duration T] [--out DIR] [--quiet]`` to ``subparsers``."""
    p = subparsers.add_parser(
        "perturbation", help="elastic -> reduced study: deviations vs eps, fitted slopes",
        description="Run the elastic closed loop (k = kbar/eps^2, c = cbar/eps, attitude layer "
                    "off) for each eps and the reduced closed loop with the same controller, "
                    "reference and initial data; write perturbation.json (max deviations of rod "
                    "position, rod attitude, cable directions, rod velocity; fitted slopes) and "
                    "perturbation.png/.pdf (log-log).")
    p.add_argument("--eps", type=eps_list, default=list(DEFAULT_EPS), metavar="LIST",
                   help="comma-separated eps values (default "
                        + ",".join(f"{e:g}" for e in DEFAULT_EPS) + ")")
    p.add_argument("--kbar", type=positive_float, default=DEFAULT_KBAR,
                   help=f"k = kbar/eps^2 (default {DEFAULT_KBAR:g})")
    p.add_argument("--cbar", type=nonnegative_float, default=None,
                   help="c = cbar/eps (default 2 sqrt(kbar m_Q), critical damping of one cable)")
    p.add_argument("--start", choices=("static", "unstretched"), default="static",
                   help="initial cable length: static stretch L_c + T/k, or L_c")
    p.add_argument("--duration", type=positive_float, default=DEFAULT_DURATION,
                   help=f"horizon, s (default {DEFAULT_DURATION:g})")
    p.add_argument("--out", type=Path, default=Path("out/perturbation"), help="output folder")
    add_force_option(p)
    p.add_argument("--no-dt-check", action="store_true",
                   help="skip the re-runs at twice the step (the convergence check in dt)")
    p.add_argument("--quiet", action="store_true", help="print only the table")
    p.set_defaults(handler=cmd_perturbation)
    return p


def _failures(study: dict) -> str:
    """``reduced: ...; eps = 0.1: ...``: the runs of ``study`` that stopped, and why."""
    failed = [f"eps = {r['eps']:g}: {r['failure']}" for r in study["runs"]
              if r["status"] != "completed"]
    if study["reduced"]["status"] != "completed":
        failed.insert(0, f"reduced: {study['reduced']['failure']}")
    return "; ".join(failed)


def cmd_perturbation(args) -> int:
    """Run ``twinlift perturbation``: 0 when every run completed, 1 when one stopped (the files
    are still written), 2 on bad input (one line)."""
    quiet = bool(getattr(args, "quiet", False))

    def say(message: str) -> None:
        if not quiet:
            print(message, flush=True)

    try:
        refuse_overwrite("perturbation", args.out, "perturbation.json",
                         getattr(args, "force", False))
        study = run_perturbation_study(
            eps_list=args.eps, kbar=args.kbar, cbar=args.cbar, start=args.start,
            duration=args.duration, check_dt=not getattr(args, "no_dt_check", False),
            progress=say)
    except ScenarioError as exc:
        print(f"twinlift: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    paths = write_perturbation(study, args.out)
    print(summary_table(study))
    if not quiet:
        print(f"perturbation.json and perturbation.png/.pdf in {args.out}/")
    if not study["all_completed"]:
        print(f"twinlift: a run stopped: {_failures(study)} (results in {paths['json']})",
              file=sys.stderr)
        return EXIT_FAILED_RUN
    return EXIT_OK
