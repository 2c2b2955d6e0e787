"""``twinlift compare``: control laws side by side on the same plant (the library:
:mod:`twinlift.analysis.compare`; ``docs/compare.md``)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from twinlift.cli.argtypes import nonnegative_float, positive_float
from twinlift.cli.common import EXIT_BAD_INPUT, EXIT_OK, add_force_option, refuse_overwrite
from twinlift.errors import ScenarioError
from twinlift.layout import CONTROLLER_KINDS

#: the study's built-in scenario names (twinlift.analysis.compare.study_scenarios)
STUDY_NAMES = ("paper", "aggressive", "gusts", "heavy-rod")


def _nonnegative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: give a whole number >= 0") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r}: give a whole number >= 0")
    return value


def add_compare_parser(subparsers) -> argparse.ArgumentParser:
    """Add ``twinlift compare SCENARIO... [--controllers LIST] [--samples N] [--seed S]
    [--duration T] [--out DIR] [--force] [--quiet]`` to ``subparsers``."""
    p = subparsers.add_parser(
        "compare", help="controllers side by side: tracking, thrust, tension, robustness",
        description="For each scenario and controller: a nominal run and a robustness batch "
                    "(rod mass +-30 % on the plant, cables tilted <= 0.2 rad); writes "
                    "compare.csv, compare.md, compare.json and compare_errors.png, "
                    "compare_bars.png (docs/compare.md).")
    p.add_argument("scenarios", nargs="+", metavar="SCENARIO",
                   help="a scenario TOML file or a study name: " + ", ".join(STUDY_NAMES))
    every = ",".join(CONTROLLER_KINDS)
    p.add_argument("--controllers", default=every,
                   help=f"comma-separated controller kinds (default {every})")
    p.add_argument("--samples", type=_nonnegative_int, default=256,
                   help="robustness batch size per pair (default 256; 0: none)")
    p.add_argument("--seed", type=_nonnegative_int, default=0, help="seed of the batch design")
    p.add_argument("--duration", type=positive_float, default=None,
                   help="override every scenario's solver.duration, s")
    p.add_argument("--settle-after", type=nonnegative_float, default=None,
                   help="s; the windowed metrics (rms.*) start here (default: 5 s, or half the "
                        "run when shorter)")
    p.add_argument("--out", type=Path, default=Path("out/compare"), help="output folder")
    add_force_option(p)
    p.add_argument("--quiet", action="store_true", help="print only the table")
    p.set_defaults(handler=cmd_compare)
    return p


def _scenarios(names, duration):
    """``{name: Scenario}`` of the positional arguments (files or study names)."""
    from twinlift.analysis.compare import study_scenarios
    from twinlift.scenario import load_scenario

    study = study_scenarios(20.0 if duration is None else duration)
    out = {}
    for name in names:
        if Path(name).suffix == ".toml" or Path(name).exists():
            sc = load_scenario(name)
            if duration is not None:
                sc = sc.replace({"solver.duration": duration})
            key = sc.name
        elif name in study:
            sc, key = study[name], name
        else:
            raise ScenarioError(f"SCENARIO = {name!r}: not a file; allowed study names: "
                                f"{', '.join(STUDY_NAMES)}", field="SCENARIO")
        if key in out:
            raise ScenarioError(f"SCENARIO = {name!r}: the name {key!r} is given twice",
                                field="SCENARIO")
        out[key] = sc
    return out


def cmd_compare(args) -> int:
    """Run ``twinlift compare``: 0 on success (runs that stop are rows of the table), 2 on bad
    input (one line)."""
    from twinlift.analysis.compare import (
        markdown_table,
        parse_controllers,
        run_comparison,
        write_comparison,
    )

    def say(message: str) -> None:
        if not args.quiet:
            print(message, flush=True)

    try:
        refuse_overwrite("compare", args.out, "compare.json", args.force)
        kinds = parse_controllers(args.controllers)
        scenarios = _scenarios(args.scenarios, args.duration)
        comparison = run_comparison(scenarios, kinds, samples=args.samples, seed=args.seed,
                                    progress=say, settle_after=args.settle_after)
    except ScenarioError as exc:
        print(f"twinlift: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    write_comparison(comparison, args.out, {
        "scenarios": list(scenarios), "controllers": kinds, "samples": args.samples,
        "seed": args.seed, "duration": args.duration})
    print(markdown_table(comparison.table), end="")
    if len(comparison.paired):
        print()
        print(f"paired differences on the same {args.samples} samples (controller − reference; "
              "95 % intervals):")
        print(markdown_table(comparison.paired), end="")
    say(f"compare.csv, compare.md, compare_paired.csv, compare.json and figures (PNG) in "
        f"{args.out}/")
    return EXIT_OK
