"""``twinlift robustness``: the vehicle knobs one at a time (success probabilities, thresholds,
curves) or two at once (``--map``) (the library: :mod:`twinlift.analysis.robustness`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from twinlift.analysis.robustness import (
    KNOBS,
    SPACINGS,
    robustness_map,
    robustness_study,
    write_robustness,
    write_robustness_map,
)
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
    [--seeds N] [--level P] [--spacing S] [--range KNOB=EASIEST,HARDEST] [--map KX,KY]
    [--out DIR]``."""
    p = subparsers.add_parser(
        "robustness", help="success probability and limits of motor lag, delay, control "
                           "rate, thrust limit and noise",
        description="Vary one vehicle knob at a time around the scenario: the success "
                    "probability over the noise seeds (Wilson interval) and the tracking error "
                    "against the knob, every bracket where success changes refined, the "
                    "threshold at a stated level, non-monotone regions; or two knobs at once "
                    "as a map (--map) (docs/robustness.md).")
    p.add_argument("scenario", nargs="?", type=Path, help="scenario TOML file")
    p.add_argument("--preset", help="use a preset instead of a file")
    p.add_argument("--knobs", default=",".join(KNOBS),
                   help=f"comma-separated knobs (default: all of {', '.join(KNOBS)})")
    p.add_argument("--points", type=int, default=9, help="grid points per knob (>= 3)")
    p.add_argument("--seeds", type=int, default=3,
                   help="measurement-noise seeds 0 .. N-1 (the probabilities' trials)")
    p.add_argument("--rel-tol", type=float, default=0.01,
                   help="relative width at which a bracket's bisection stops")
    p.add_argument("--criterion", choices=("success", "converged"), default="success",
                   help="what counts as success: the verdict (docs/verdict.md; a flipped "
                        "vehicle fails) or the old all-norm 'converged'")
    p.add_argument("--level", type=float, default=0.95,
                   help="the success probability whose 95%% Wilson lower bound the threshold "
                        "must reach, in (0, 1] (default 0.95)")
    p.add_argument("--spacing", choices=SPACINGS, default="auto",
                   help="grid spacing (default auto: log when the range spans more than a "
                        "decade or starts at 0)")
    p.add_argument("--range", action="append", default=[], metavar="KNOB=EASIEST,HARDEST",
                   dest="ranges",
                   help="a knob's range in its unit (thrust_max: multiples of the hover "
                        "thrust; control_rate: EASIEST may be 'none', every plant step); "
                        "repeatable")
    p.add_argument("--map", metavar="KNOB_X,KNOB_Y",
                   help="two knobs at once: the success probability on a 2-D grid "
                        "(robustness_map.json/.csv/.png) instead of the one-knob study")
    p.add_argument("--map-points", type=int, default=7, help="grid points per map axis (>= 3)")
    p.add_argument("--integrator", choices=("euler", "rk4-zoh"),
                   help="time integrator (the vehicle holds its inputs over each step; a "
                        "scenario's rk4 runs as rk4-zoh unless given)")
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


def _parse_ranges(items: list[str]) -> dict:
    """``KNOB=EASIEST,HARDEST`` items as ``{knob: (easiest, hardest)}``."""
    ranges = {}
    for item in items:
        name, _, text = item.partition("=")
        name = name.strip()
        parts = [t.strip() for t in text.split(",")]
        if name not in KNOBS or len(parts) != 2:
            raise ScenarioError(f"--range {item!r}: expected KNOB=EASIEST,HARDEST with KNOB "
                                f"one of {', '.join(KNOBS)}", field="ranges")
        try:
            lo = None if parts[0].lower() == "none" and name == "control_rate" \
                else float(parts[0])
            ranges[name] = (lo, float(parts[1]))
        except ValueError:
            raise ScenarioError(f"--range {item!r}: {text!r} are not two numbers",
                                field=f"ranges.{name}") from None
    return ranges


def _fmt(v, unit: str = "") -> str:
    if v is None:
        return "none"
    return f"{v:.4g}" + (f" {unit}" if unit and unit != "factor" else "")


def _bracket_text(b, unit: str) -> str:
    a, c = b
    if a is None and c is None:
        return ""
    if c is None:
        return f"(every value run passes; >= {_fmt(a, unit)})"
    if a is None:
        return f"(the easiest value {_fmt(c, unit)} already misses it)"
    return f"[{_fmt(a)}, {_fmt(c)}] {unit if unit != 'factor' else ''}".rstrip()


def _print_knob(name: str, r) -> None:
    word = "max" if r.harder == "larger" else "min"
    trials = "1 run per value (deterministic: success is 0 or 1 exactly)" if r.deterministic \
        else f"{len(r.seeds)} seeds per value"
    print(f"  {name} ({word}), {r.unit}: {trials}; {r.runs} runs in {r.batches} batches, "
          f"{r.elapsed_s:.1f} s")
    head = f"threshold (P >= {r.level:g})"
    if r.level_reachable:
        t = r.threshold_level
        print(f"    {head:<22} {_fmt(t, r.unit):<14} "
              f"{_bracket_text(r.threshold_level_bracket, r.unit)}")
    else:
        print(f"    {head:<22} unreachable: with {len(r.seeds)} seeds all "
              f"passing the Wilson lower bound is {r.best_lower_bound:.3g} < {r.level:g}")
    print(f"    {'every seed passes':<22} {_fmt(r.threshold_all_pass, r.unit):<14} "
          f"{_bracket_text(r.threshold_all_pass_bracket, r.unit)}")
    if name == "thrust_max" and r.threshold_all_pass is not None:
        f = r.extra["hover_thrust_N"]
        print(f"    {'':<22} = {r.threshold_all_pass / f:.3g} x the hover thrust "
              f"{f:.3g} N")
    own = _fmt(r.own_value, r.unit)
    m = f"margin {r.margin:.3g}x ({r.margin_of})" if r.margin is not None \
        else "no finite margin"
    print(f"    {'the scenario':<22} {own:<14} ({r.own_note}); {m}")
    if r.non_monotone:
        spans = ", ".join(f"[{_fmt(g['easier'])}, {_fmt(g['harder'])}]"
                          for g in r.non_monotone)
        print(f"    {'non-monotone':<22} fails then passes in {len(r.non_monotone)} "
              f"bracket(s): {spans} {r.unit if r.unit != 'factor' else ''}".rstrip())
    else:
        print(f"    {'non-monotone':<22} none seen among the values run")


def _print_study(study: dict, out: Path) -> None:
    first = next(iter(study.values()))
    print(f"robustness: one knob at a time (threshold = the hardest value at which it and every "
          f"easier value succeed with a {100 * first.confidence:g} % Wilson lower bound >= "
          f"the level)")
    for name, r in study.items():
        _print_knob(name, r)
    print(f"  robustness.json, robustness.csv and the figure in {out}/")


def _print_map(m, out: Path) -> None:
    runs = "1 run per cell (deterministic)" if m.deterministic else \
        f"{m.trials} seeds per cell"
    print(f"robustness map: {m.knob_x} x {m.knob_y}, success probability, {runs}; "
          f"{m.runs} runs, {m.elapsed_s:.1f} s")
    corner = f"{m.knob_y} / {m.knob_x}"
    print(f"  {corner:>30} " + " ".join(f"{x:>8.3g}" for x in m.x_values))
    for y, row in zip(m.y_values, m.probability, strict=True):
        print(f"  {y:>30.4g} " + " ".join(f"{p:>8.2f}" for p in row))
    print(f"  robustness_map.json, robustness_map.csv and the figure in {out}/")


def _map_knobs(text: str) -> tuple[str, str]:
    parts = [k.strip() for k in text.split(",") if k.strip()]
    if len(parts) != 2 or any(k not in KNOBS for k in parts) or parts[0] == parts[1]:
        raise ScenarioError(f"map = {text!r}: need two different knobs KNOB_X,KNOB_Y of "
                            f"{', '.join(KNOBS)}", field="map")
    return parts[0], parts[1]


def cmd_robustness(args) -> int:
    """Run ``twinlift robustness``: 0 when the study was written, 2 on bad input."""
    try:
        scenario = scenario_of(args)
        changes = {f"solver.{name}": value for name, value in (
            ("integrator", args.integrator), ("duration", args.duration)) if value is not None}
        if args.estimator is not None:
            changes["estimator.kind"] = args.estimator
        if args.integrator is None and scenario.solver.integrator == "rk4":
            # the knobs are a vehicle's, and a vehicle holds its inputs over each step: rk4's
            # stage-wise controller has no such thing (paper-full's default)
            changes["solver.integrator"] = "rk4-zoh"
            print("note: solver.integrator rk4 -> rk4-zoh (a vehicle holds its inputs over "
                  "each step; --integrator to choose)", file=sys.stderr)
        if changes:
            scenario = scenario.replace(changes)
        ranges = _parse_ranges(args.ranges)
        if args.seeds < 1:
            raise ScenarioError(f"seeds = {args.seeds}: need at least 1", field="seeds")
        if args.map is not None:
            knob_x, knob_y = _map_knobs(args.map)
            refuse_overwrite("robustness", args.out, "robustness_map.json",
                             getattr(args, "force", False))
            result = robustness_map(scenario, knob_x, knob_y, points=args.map_points,
                                    seeds=range(args.seeds), ranges=ranges,
                                    spacing=args.spacing, threads=args.threads,
                                    criterion=args.criterion)
        else:
            refuse_overwrite("robustness", args.out, "robustness.json",
                             getattr(args, "force", False))
            knobs = tuple(k.strip() for k in str(args.knobs).split(",") if k.strip())
            study = robustness_study(scenario, knobs, points=args.points,
                                     seeds=range(args.seeds), rel_tol=args.rel_tol,
                                     threads=args.threads, ranges=ranges,
                                     spacing=args.spacing, level=args.level,
                                     criterion=args.criterion)
    except ScenarioError as exc:
        print(f"twinlift: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.map is not None:
        write_robustness_map(result, scenario, args.out, figure_formats(args.pdf))
        _print_map(result, args.out)
    else:
        write_robustness(study, scenario, args.out, figure_formats(args.pdf))
        _print_study(study, args.out)
    return EXIT_OK
