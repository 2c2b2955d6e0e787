"""``twinlift sweep``: many randomized scenarios in chunks, in-process or on a Dask cluster
(the library: :mod:`twinlift.sweep`)."""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

from twinlift import sweep
from twinlift.cli.argtypes import nonnegative_int, positive_int
from twinlift.cli.common import (
    EXIT_BAD_INPUT,
    EXIT_FAILED_RUN,
    EXIT_INTERRUPTED,
    EXIT_OK,
    notes_and_warnings,
    scenario_of,
)
from twinlift.errors import InitialStateProjectedWarning, ScenarioError
from twinlift.layout import ERROR_NAMES


def add_sweep_parser(subparsers) -> argparse.ArgumentParser:
    """Add ``twinlift sweep`` to the CLI's subparsers; returns the new parser."""
    p = subparsers.add_parser(
        "sweep", help="randomized scenarios of a scenario's [sweep] table, in-process or on Dask",
        description="Draw --samples samples of the scenario's [sweep] table (see docs/sweeps.md), "
                    "simulate each (reduced model), and write sweep.h5, sweep.json, worst-case "
                    "scenarios and figures to --out. Exit 0 when the sweep ran (whatever the "
                    "samples did), 1 when it could not complete, 2 on bad input, 130 on Ctrl-C "
                    "(finished chunks are kept: --resume continues).")
    p.add_argument("scenario", nargs="?", type=Path,
                   help="scenario TOML file (with a [sweep] table)")
    p.add_argument("--preset", help="use a preset instead of a file (the presets have no "
                   "[sweep] table: with --replicates, N identical copies)")
    p.add_argument("--samples", type=positive_int, help="number of samples (default: the "
                   "[sweep] table's samples)")
    p.add_argument("--seed", type=nonnegative_int,
                   help="seed of the design (default: the table's seed)")
    p.add_argument("--workers", type=positive_int,
                   help="start a local Dask cluster of K worker processes (loopback)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="use an existing Dask cluster, e.g. tcp://10.0.0.5:8786")
    p.add_argument("--chunk-size", type=positive_int, dest="chunk_size",
                   help="samples per chunk (default: the table's chunk_size, 256)")
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (default out/sweep-<name>)")
    p.add_argument("--resume", action="store_true",
                   help="continue the sweep in --out, skipping finished chunks")
    p.add_argument("--replicates", action="store_true",
                   help="allow a scenario whose samples are all the same (no [sweep] table, or "
                        "one that varies nothing): N identical copies")
    p.add_argument("--worst", type=int, default=5, help="worst cases to keep as scenarios")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar, short summary")
    p.set_defaults(handler=cmd_sweep)
    return p


def _print_summary(summary: dict, out: Path, quiet: bool) -> None:
    """The sweep's closing lines: converged fraction; with ``quiet`` False also the error
    quantiles, settling times, the worst cases and the throughput."""
    n = summary.get("n", 0)
    if n == 0:
        print(f"no samples finished; output in {out}/")
        return
    line = (f"{summary['n']} of {summary['samples']} samples: "
            f"{100 * summary['fraction_converged']:.1f}% converged, "
            f"{summary['n_stopped']} stopped")
    if summary.get("fatal_events"):
        line += " (" + ", ".join(f"{k}: {v}" for k, v in summary["fatal_events"].items()) + ")"
    print(line)
    if "fraction_success" in summary:  # the verdict, with its interval and reasons
        lo, hi = summary["success_interval"]
        reasons = ", ".join(f"{k}: {v}" for k, v in summary["failures"].items())
        print(f"succeeded: {100 * summary['fraction_success']:.1f}% (95 % interval "
              f"{100 * lo:.1f}-{100 * hi:.1f}%)" + (f"; failed on {reasons}" if reasons else ""))
    if quiet:
        return
    q = summary["final_error_quantiles"]
    print("final error norms        median        q95        max")
    for e in ERROR_NAMES:
        if q[e] is not None:
            print(f"  |{e}|".ljust(22) + f"{q[e]['q50']:>10.3e} {q[e]['q95']:>10.3e} "
                  f"{q[e]['max']:>10.3e}")
    s = summary.get("settling_time_quantiles")
    if s:
        print(f"settling time (s): median {s['q50']:.3g}, q95 {s['q95']:.3g}; "
              f"{summary['n_never_settled']} never settle")
    for w in summary.get("worst", [])[:3]:
        print(f"worst: sample {w['sample']} ({w['status']}, |z(T)| = "
              f"{w['final_error_magnitude'] if w['final_error_magnitude'] is not None else 'n/a'})"
              f" -> {w['rerun']}" + ("" if w["reproducible_with_run"] else "  [see notes]"))
    if summary.get("scenario_steps_per_s"):
        compiled = (f" (after {summary['compile_s']:.1f} s of compiling, not counted)"
                    if summary.get("compile_s") else "")
        print(f"{summary['elapsed_s']:.1f} s, {summary['scenario_steps_per_s']:.3g} "
              f"scenario-steps/s{compiled}")
    print(f"sweep.h5, sweep.json, worst/ and figures in {out}/")


def cmd_sweep(args) -> int:
    """``twinlift sweep``: exit 0 ran, 1 could not complete, 2 bad input, 130 interrupted."""
    try:
        scenario = scenario_of(args)
        out = args.out or Path("out") / f"sweep-{scenario.name}"
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", InitialStateProjectedWarning)
            # through the module: tests replace sweep.run_sweep
            outcome = sweep.run_sweep(scenario, samples=args.samples, seed=args.seed, out=out,
                                      workers=args.workers, scheduler=args.scheduler,
                                      chunk_size=args.chunk_size, resume=args.resume,
                                      replicates=getattr(args, "replicates", False),
                                      progress=not args.quiet, worst=args.worst,
                                      figures=not args.no_figures)
        notes = notes_and_warnings(caught)  # prints the other warnings (solver.dt) at once
        if not args.quiet:
            for note in notes:
                print(f"note: {note}")
    except ScenarioError as exc:
        print(f"twinlift: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except sweep.SweepFailed as exc:
        print(f"twinlift: sweep failed: {exc} (finished chunks are kept: rerun with --resume)",
              file=sys.stderr)
        return EXIT_FAILED_RUN
    _print_summary(outcome.summary, outcome.out, args.quiet)
    if outcome.status == "interrupted":
        print(f"twinlift: interrupted after {outcome.summary['samples_done']} of "
              f"{outcome.summary['samples']} samples (saved in {outcome.out}; continue with "
              f"--resume)", file=sys.stderr)
        return EXIT_INTERRUPTED
    return EXIT_OK
