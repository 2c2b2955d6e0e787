"""``twinlift reproduce``, ``twinlift run`` and ``twinlift scenario``: one run, its files, presets.

Light at import (argparse and the layout constants): ``twinlift run --help`` loads no NumPy.
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
from collections.abc import Sequence
from pathlib import Path

from twinlift.cli.argtypes import positive_float
from twinlift.cli.common import (
    EXIT_FAILED_RUN,
    EXIT_OK,
    add_force_option,
    add_pdf_option,
    figure_formats,
    figures_note,
    refuse_overwrite,
    scenario_of,
    sigterm_as_ctrl_c,
    simulate_quietly,
)
from twinlift.layout import ERROR_NAMES, FEEDFORWARD_MODES, INTEGRATORS

PRESETS_REPRODUCED = ("paper", "paper-physical")


# ------------------------------------------------------------------------------------------
# parsers
# ------------------------------------------------------------------------------------------


def add_reproduce_parser(subparsers) -> argparse.ArgumentParser:
    """Add ``twinlift reproduce [--out DIR] [--quiet] [--pdf] [--force]``; returns its parser."""
    p = subparsers.add_parser("reproduce", help="the paper's simulation for both presets: "
                              "figures, summary.json, run.h5")
    p.add_argument("--out", type=Path, default=Path("out/reproduce"), help="output folder")
    p.add_argument("--quiet", action="store_true", help="print only the table")
    add_pdf_option(p)
    add_force_option(p)
    p.set_defaults(handler=cmd_reproduce)
    return p


def add_run_parser(subparsers) -> argparse.ArgumentParser:
    """Add ``twinlift run SCENARIO.toml | --preset NAME`` and its overrides; returns its parser."""
    p = subparsers.add_parser("run", help="simulate a scenario file (or a preset)")
    p.add_argument("scenario", nargs="?", type=Path, help="scenario TOML file")
    p.add_argument("--preset", help="use a preset instead of a file")
    p.add_argument("--out", type=Path, default=None, help="output folder (default out/<name>)")
    figures = p.add_mutually_exclusive_group()
    figures.add_argument("--no-figures", action="store_true", help="skip the figures")
    add_pdf_option(figures)
    p.add_argument("--quiet", action="store_true")
    add_force_option(p)
    p.add_argument("--integrator", choices=[*sorted(INTEGRATORS), "radau", "lsoda"],
                   help="time integrator")
    p.add_argument("--dt", type=positive_float, help="time step, s")
    p.add_argument("--duration", type=positive_float, help="final time, s")
    p.add_argument("--feedforward", choices=sorted(FEEDFORWARD_MODES),
                   help="cable-loop feed-forward (exact, no-cable-acceleration, none)")
    p.add_argument("--engine", choices=("native", "mujoco"),
                   help="the plant the controller flies: native (default) or mujoco (elastic "
                        "cables, rk4/rk4-zoh; needs twinlift[mujoco]; docs/mujoco.md)")
    p.set_defaults(handler=cmd_run)
    return p


def add_scenario_parser(subparsers) -> argparse.ArgumentParser:
    """Add ``twinlift scenario show PRESET | list | check FILE``; returns its parser."""
    p = subparsers.add_parser("scenario", help="presets and scenario files")
    ssub = p.add_subparsers(dest="scenario_command", required=True,
                            parser_class=type(p))
    s = ssub.add_parser("show", help="print a preset as TOML (the start of every own scenario)")
    s.add_argument("preset")
    ssub.add_parser("list", help="list the presets")
    s = ssub.add_parser("check", help="validate a scenario file")
    s.add_argument("file", type=Path)
    p.set_defaults(handler=cmd_scenario)
    return p


# ------------------------------------------------------------------------------------------
# writing a run
# ------------------------------------------------------------------------------------------


def _write_run(result, out: Path, formats: Sequence[str] = ()) -> dict:
    """Archive, summary and figures of one run into ``out``; returns the summary.

    ``formats``: the figure formats (``("png",)``, ``("png", "pdf")``); empty: no figures.
    """
    out.mkdir(parents=True, exist_ok=True)
    result.save(out / "run.h5")
    summary = result.summary()
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if formats and result.t.size > 1:
        from twinlift.viz.plots import model_figures, paper_figures

        paper_figures(result, out, formats=formats)
        # tensions; cable stretch, thrust, attitude errors if recorded
        model_figures(result, out, formats=formats)
    return summary


def _write_runs(jobs: list[tuple]) -> list[dict]:
    """:func:`_write_run` of each ``(result, out, formats)``, in parallel processes when there
    are several jobs and cores; the summaries in the order of ``jobs``.

    Forked workers start at once (nothing to import again); a process that may hold a lock in
    another thread (see :func:`_fork_is_safe`) spawns fresh interpreters instead.
    """
    import multiprocessing
    import os
    from concurrent.futures import ProcessPoolExecutor

    workers = min(len(jobs), os.cpu_count() or 1)
    if workers < 2:
        return [_write_run(*job) for job in jobs]
    method = "fork" if _fork_is_safe() else "spawn"
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context(method)) as pool:
        return list(pool.map(_write_run, *zip(*jobs, strict=True)))


def _fork_is_safe() -> bool:
    """Whether a forked child of this process cannot deadlock on a lock another thread held.

    False with a Python thread besides the main one (a Dask or progress-bar thread, a test's
    thread) or once a Numba parallel kernel has started its thread pool (tests calling ``main``
    in-process after parallel kernels, say). The native threads that NumPy's and SciPy's
    OpenBLAS start at import do not count: OpenBLAS stops them around ``fork``
    (``pthread_atfork``), which is what makes NumPy programs forkable at all.
    """
    import multiprocessing

    if "fork" not in multiprocessing.get_all_start_methods() or threading.active_count() != 1:
        return False
    numba = sys.modules.get("numba")
    if numba is None:
        return True
    try:
        numba.threading_layer()
    except ValueError:  # "not initialized": no parallel kernel has run in this process
        return True
    return False


def _final_error_table(summaries: dict[str, dict]) -> str:
    """The closing table: final error norms, least tension, peak applied |u| (and |M|), peak
    tilt and the verdict, one column per run."""
    names = list(summaries)
    width = max(12, *(len(n) for n in names))
    completed = all(summaries[n]["status"] == "completed" for n in names)
    # a run that stopped early shows its errors where it stopped, and says when
    title = "final errors at t = T" if completed else "errors at the last sample"
    label = max(21, len(title))  # the completed table keeps its columns
    lines = [title.ljust(label) + "".join(f"  {n:>{width}}" for n in names)]

    def cell(value, spec):  # a run stopped before its first sample has no numbers
        return f"  {'-':>{width}}" if value is None else f"  {value:>{width}{spec}}"

    if not completed:
        lines.append("  at t (s)".ljust(label) + "".join(cell(summaries[n]["t_final"], ".4g")
                                                      for n in names))
        lines.append("  status".ljust(label) + "".join(f"  {summaries[n]['status']:>{width}}"
                                                    for n in names))

    for key in ERROR_NAMES:
        lines.append(f"  |{key}|".ljust(label) + "".join(
            cell(summaries[n]["final"][key], ".3e") for n in names))
    lines.append("  min tension (N)".ljust(label) + "".join(
        cell(None if None in summaries[n]["tension_min"] else min(summaries[n]["tension_min"]),
             ".3f") for n in names))
    lines.append("  peak |u| (N)".ljust(label) + "".join(
        cell(None if None in summaries[n]["u_peak"] else max(summaries[n]["u_peak"]), ".3f")
        for n in names))
    if any(summaries[n].get("moment_peak", [None])[0] is not None for n in names):
        lines.append("  peak |M| (N m)".ljust(label) + "".join(
            cell(None if None in summaries[n]["moment_peak"] else
                 max(summaries[n]["moment_peak"]), ".3f") for n in names))
    lines.append("  peak tilt (deg)".ljust(label) + "".join(
        cell(None if None in summaries[n]["tilt_max"] else max(summaries[n]["tilt_max"]), ".1f")
        for n in names))
    # the verdict (docs/verdict.md): success, or the failed criteria
    lines.append("  verdict".ljust(label) + "".join(
        f"  {(summaries[n]['verdict']['failure'] or 'success'):>{width}}" for n in names))
    return "\n".join(lines)


# ------------------------------------------------------------------------------------------
# handlers
# ------------------------------------------------------------------------------------------


def cmd_reproduce(args) -> int:
    """Run ``twinlift reproduce``: 0, or 1 when a preset's run stopped (its files are written)."""
    from twinlift.scenario import Scenario

    status = EXIT_OK
    for preset in PRESETS_REPRODUCED:
        refuse_overwrite("reproduce", args.out / preset, "run.h5", args.force)
    results = {}
    for preset in PRESETS_REPRODUCED:
        result, notes = simulate_quietly(Scenario.preset(preset),
                                         progress=False if args.quiet else None)
        if not args.quiet:
            for note in notes:
                print(f"[{preset}] note: {note}")
        results[preset] = result
    # the runs take milliseconds; writing the figures (matplotlib) takes seconds per preset:
    # one process per preset, as many at a time as there are cores
    formats = figure_formats(args.pdf)
    jobs = [(results[p], args.out / p, formats) for p in PRESETS_REPRODUCED]
    summaries = dict(zip(PRESETS_REPRODUCED, _write_runs(jobs), strict=True))
    for preset, result in results.items():
        if not result.ok:
            print(f"[{preset}] {result.failure_message()}", file=sys.stderr)
            status = EXIT_FAILED_RUN
    print(_final_error_table(summaries))
    if not args.quiet:
        print(f"{figures_note(formats)}, run.h5 and summary.json in {args.out}/<preset>/")
    return status


@sigterm_as_ctrl_c
def cmd_run(args, received) -> int:
    """Run ``twinlift run``: 0; 1 when the run stopped; 128 + signal when interrupted."""
    scenario = scenario_of(args)
    out = args.out or Path("out") / scenario.name
    refuse_overwrite("run", out, "run.h5", args.force)
    overrides = {k: getattr(args, k) for k in ("integrator", "dt", "duration", "feedforward",
                                               "engine") if getattr(args, k) is not None}
    result, notes = simulate_quietly(scenario, progress=False if args.quiet else None,
                                     **overrides)
    if not args.quiet:
        for note in notes:
            print(f"note: {note}")
    formats = () if args.no_figures else figure_formats(args.pdf)
    summary = _write_run(result, out, formats)
    print(_final_error_table({scenario.name: summary}))
    for event in result.events:
        if not event.fatal and not args.quiet:
            print(f"event: {event.message}")
    if result.status == "interrupted":
        print(f"twinlift: interrupted at t = {result.t[-1] if result.t.size else 0.0:.6g} s "
              f"(partial result saved in {out})", file=sys.stderr)
        return 128 + int(received["signum"])  # 130 after Ctrl-C, 143 after SIGTERM
    if not result.ok:
        print(f"twinlift: run stopped: {result.failure_message()} "
              f"(partial result saved in {out})", file=sys.stderr)
        return EXIT_FAILED_RUN
    if not args.quiet:
        written = f"run.h5, summary.json and {figures_note(formats)}" if formats and \
            result.t.size > 1 else "run.h5 and summary.json (no figures)"
        print(f"{written} in {out}/")
    return EXIT_OK


def cmd_scenario(args) -> int:
    """Run ``twinlift scenario show | list | check``: 0 (bad input raises ScenarioError)."""
    from twinlift.scenario import PRESETS, Scenario, load_scenario

    if args.scenario_command == "show":
        text = Scenario.preset(args.preset).to_toml()
        sys.stdout.flush()
        sys.stdout.buffer.write(text.encode("utf-8"))  # TOML is UTF-8 whatever the locale
        sys.stdout.buffer.flush()
    elif args.scenario_command == "list":
        for name in sorted(PRESETS):
            print(f"{name:16s} {Scenario.preset(name).description}")
    else:
        from twinlift.feasibility import (
            hover_margins,
            hover_thrust,
            inertia_problems,
            radii_of_gyration,
        )

        sc = load_scenario(args.file)
        print(f"{args.file}: valid scenario {sc.name!r} ({sc.model} model, "
              f"{sc.solver.integrator}, dt = {sc.solver.dt} s, T = {sc.solver.duration} s)")
        for field, margin in hover_margins(sc).items():
            verdict = "cannot hover" if margin < 1.0 else "thrust-to-hover ratio"
            print(f"  {field}: {margin * hover_thrust(sc):.4g} N = {margin:.2f} x the hover "
                  f"thrust {hover_thrust(sc):.4g} N ({verdict})")
        radii = ", ".join(f"{r:.3g}" for r in radii_of_gyration(sc.params))
        print(f"  params.J_Q: radii of gyration sqrt(J/m_Q) = {radii} m (the root-mean-square "
              "distance of the frame's mass from each principal axis; errata E32)")
        for problem in inertia_problems(sc):
            print(f"  {problem}")
    return EXIT_OK
