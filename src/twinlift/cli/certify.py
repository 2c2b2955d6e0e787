"""``twinlift certify`` and ``twinlift disturb``: the Theorem 4.1 certificate and the Theorem 6.1
disturbance study of a scenario (the library: :mod:`twinlift.analysis.certify`,
:mod:`twinlift.analysis.disturbance_bound`)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from twinlift.analysis.certify import certify
from twinlift.analysis.disturbance_bound import (
    STUDY_CHANNELS,
    disturbance_study,
    write_disturbance_study,
)
from twinlift.analysis.lyapunov import Domain
from twinlift.cli.common import (
    EXIT_BAD_INPUT,
    EXIT_FAILED_RUN,
    EXIT_OK,
    add_force_option,
    refuse_overwrite,
    refuse_overwrite_file,
    scenario_of,
)
from twinlift.errors import ScenarioError


def add_certify_parser(subparsers) -> argparse.ArgumentParser:
    """Add ``twinlift certify SCENARIO.toml | --preset NAME [--search] [--json FILE [--force]]
    [--domain psi_r,psi_q,e_x,e_v,e_w]`` to an argparse ``subparsers`` object."""
    p = subparsers.add_parser(
        "certify", help="Theorem 4.1 certificate for a scenario's gains (and a gain search)",
        description="Simulate the scenario, measure the domain its trajectory visits and "
                    "evaluate the Lyapunov certificate of Theorem 4.1 (docs/equations.md §7) "
                    "there, "
                    "on the largest certifiable scaling of it, and on a given domain.")
    p.add_argument("scenario", nargs="?", type=Path, help="scenario TOML file")
    p.add_argument("--preset", help="use a preset instead of a file")
    p.add_argument("--search", action="store_true",
                   help="search gains and constants that certify the largest domain")
    p.add_argument("--json", type=Path, default=None, help="write the full report as JSON")
    add_force_option(p, "the --json file if it exists already")
    p.add_argument("--domain", default=None, metavar="psi_r,psi_q,e_x,e_v,e_w",
                   help="a domain to certify: Psi bounds for the rod and the cables (in [0,1)), "
                        "|e_x| (m), |e_v| (m/s), |e_w| (rad/s)")
    p.set_defaults(handler=cmd_certify)
    return p


def add_disturb_parser(subparsers) -> argparse.ArgumentParser:
    """Add ``twinlift disturb SCENARIO.toml | --preset NAME --levels LIST [--out DIR]
    [--channels cables|rod_force|rod_torque|all] [--tail F]``."""
    p = subparsers.add_parser(
        "disturb", help="ultimate error under bounded disturbances vs the Theorem 6.1 bound",
        description="Simulate the scenario with |disturbance| <= each level (N) on the chosen "
                    "channels and compare the ultimate error with the bound of Theorem 6.1.")
    p.add_argument("scenario", nargs="?", type=Path, help="scenario TOML file")
    p.add_argument("--preset", help="use a preset instead of a file")
    p.add_argument("--levels", required=True, help="comma-separated disturbance bounds, N")
    p.add_argument("--channels", default="cables", choices=sorted(STUDY_CHANNELS))
    p.add_argument("--tail", type=float, default=0.25,
                   help="fraction of the run over which the ultimate error is measured")
    p.add_argument("--out", type=Path, default=Path("out/disturb"), help="output folder")
    add_force_option(p)
    p.set_defaults(handler=cmd_disturb)
    return p


def _levels(text: str) -> list[float]:
    """``--levels``: comma-separated numbers (N); ScenarioError naming the field otherwise."""
    try:
        return [float(v) for v in str(text).split(",")]
    except ValueError:
        raise ScenarioError(f"levels = {text!r}: expected comma-separated numbers (N)",
                            field="levels") from None


def _print_study(study: dict, paths: dict, out: Path) -> None:
    """The disturbance study's table: per level the measured and the bounded ultimate |z|."""
    print(f"disturb: {study['scenario']!r}, channels {', '.join(study['channels'])}")
    print("  level (N)   ultimate |z|   bound      bound/measured")
    for r in study["levels"]:
        bound = r.get("bound_z")
        cons = r.get("conservativeness")
        print(f"  {r['level']:<10.4g}  {r.get('ultimate_z') or float('nan'):<13.4g}  "
              f"{bound if bound is not None else float('nan'):<9.4g}  "
              f"{cons if cons is not None else float('nan'):.3g}")
    if study["slope"] is not None:
        print(f"  log-log slope of the ultimate error: {study['slope']:.3f}")
    print(f"  {paths['json']} and the figure in {out}/")


def cmd_disturb(args) -> int:
    """Run ``twinlift disturb``: 0 when the study was written, 2 on bad input, 1 if a run
    stopped."""
    try:
        scenario = scenario_of(args)
        refuse_overwrite("disturb", args.out, "disturbance_study.json",
                         getattr(args, "force", False))
        levels = _levels(args.levels)
        study = disturbance_study(scenario, levels, args.channels, tail=args.tail)
    except ScenarioError as exc:
        print(f"twinlift: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    paths = write_disturbance_study(study, args.out)
    _print_study(study, paths, args.out)
    if any(r["status"] != "completed" for r in study["levels"]):
        print("twinlift: a disturbed simulation stopped", file=sys.stderr)
        return EXIT_FAILED_RUN
    return EXIT_OK


def cmd_certify(args) -> int:
    """Run ``twinlift certify``: 0 when the report was produced (certified or not), 2 on bad
    input (one line), 1 when the scenario's simulation stopped (the report is still written)."""
    try:
        scenario = scenario_of(args)
        if args.json is not None:
            refuse_overwrite_file("certify", args.json, getattr(args, "force", False), "--json")
        domain = Domain.parse(args.domain) if args.domain is not None else None
        report = certify(scenario, domain=domain, search=bool(args.search))
    except ScenarioError as exc:
        print(f"twinlift: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(report.summary_text())
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report.as_dict(), indent=2) + "\n")
        print(f"report written to {args.json}")
    if report.status != "completed":
        print(f"twinlift: simulation stopped: {report.failure}", file=sys.stderr)
        return EXIT_FAILED_RUN
    return EXIT_OK
