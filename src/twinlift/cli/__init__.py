"""The ``twinlift`` command line (the contract: README.md "Command line", docs/guide.md).

Exit codes: 0 success; 1 a simulation stopped by a fatal event (the partial result is saved and
the event printed on one line); 2 bad input (one line naming the field, the value and what is
allowed).
"""

from __future__ import annotations

import argparse
import importlib
import json
import signal
import sys
import threading
import warnings
from collections.abc import Sequence
from pathlib import Path

from twinlift.argtypes import positive_float
from twinlift.errors import InitialStateProjectedWarning, ScenarioError
from twinlift.layout import ERROR_NAMES, FEEDFORWARD_MODES, INTEGRATORS

EXIT_OK = 0
EXIT_FAILED_RUN = 1
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130  # the shell's convention for SIGINT


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit code 2 (its default code, kept explicit)."""

    def error(self, message: str):
        self.exit(EXIT_BAD_INPUT, f"twinlift: error: {message}\n")


def _add_overrides(p: argparse.ArgumentParser) -> None:
    p.add_argument("--integrator", choices=[*sorted(INTEGRATORS), "radau", "lsoda"],
                   help="time integrator")
    p.add_argument("--dt", type=positive_float, help="time step, s")
    p.add_argument("--duration", type=positive_float, help="final time, s")
    p.add_argument("--feedforward", choices=sorted(FEEDFORWARD_MODES),
                   help="cable-loop feed-forward (exact, no-cable-acceleration, none)")


def build_parser(requested: str | None = None) -> argparse.ArgumentParser:
    """The argument parser; ``requested`` (the subcommand about to run) limits what is imported."""
    parser = _Parser(prog="twinlift", description="Two quadrotors carrying a rigid rod on cables: "
                     "simulation, control and studies (Goodman & Colombo, corrected).")
    from twinlift._version import __version__

    parser.add_argument("--version", action="version", version=f"twinlift {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("reproduce", help="the paper's simulation for both presets: figures, "
                       "summary.json, run.h5")
    p.add_argument("--out", type=Path, default=Path("out/reproduce"), help="output folder")
    p.add_argument("--quiet", action="store_true", help="print only the table")
    _add_pdf_option(p)
    add_force_option(p)

    p = sub.add_parser("run", help="simulate a scenario file (or a preset)")
    p.add_argument("scenario", nargs="?", type=Path, help="scenario TOML file")
    p.add_argument("--preset", help="use a preset instead of a file")
    p.add_argument("--out", type=Path, default=None, help="output folder (default out/<name>)")
    figures = p.add_mutually_exclusive_group()
    figures.add_argument("--no-figures", action="store_true", help="skip the figures")
    _add_pdf_option(figures)
    p.add_argument("--quiet", action="store_true")
    add_force_option(p)
    _add_overrides(p)

    p = sub.add_parser("scenario", help="presets and scenario files")
    ssub = p.add_subparsers(dest="scenario_command", required=True, parser_class=_Parser)
    s = ssub.add_parser("show", help="print a preset as TOML (the start of every own scenario)")
    s.add_argument("preset")
    ssub.add_parser("list", help="list the presets")
    s = ssub.add_parser("check", help="validate a scenario file")
    s.add_argument("file", type=Path)

    # the study commands import SciPy's optimisers, Dask, pandas or matplotlib: load only the one
    # asked for (none for `twinlift --help` / `--version`: they list EXTENSION_HELP)
    for module_name, add_parser, command, handler in EXTENSIONS:
        if requested == command:
            module = importlib.import_module(module_name)
            getattr(module, add_parser)(sub)
            COMMANDS[command] = getattr(module, handler)
        else:
            sub.add_parser(command, help=EXTENSION_HELP[command], add_help=False)
    return parser


# ------------------------------------------------------------------------------------------
# commands
# ------------------------------------------------------------------------------------------


def _add_pdf_option(p) -> None:
    """``--pdf``: vector PDFs besides the PNG figures (``p``: a parser or an argument group)."""
    p.add_argument("--pdf", action="store_true",
                   help="also write every figure as a vector PDF (default: PNG only, 150 dpi; "
                   "PDFs take about as long again)")


def _figure_formats(pdf: bool) -> tuple[str, ...]:
    """The figure formats the CLI writes: PNG, and PDF with ``--pdf``."""
    return ("png", "pdf") if pdf else ("png",)


def _figures_note(formats: Sequence[str]) -> str:
    """``figures (PNG)`` or ``figures (PNG and PDF)`` for the closing line of a command."""
    return "figures (" + " and ".join(f.upper() for f in formats) + ")"


def add_force_option(p: argparse.ArgumentParser) -> None:
    """``--force``: the only way to overwrite a result folder of an earlier run."""
    p.add_argument("--force", action="store_true",
                   help="overwrite the result already in the output folder")


def refuse_overwrite(command: str, folder: Path, marker: str, force: bool) -> None:
    """Raise :class:`ScenarioError` (exit 2) if ``folder/marker`` exists and not ``force``.

    ``marker`` is the file a finished command leaves (``run.h5``, ``disturbance_study.json``);
    called before any work, so a refused command changes nothing.
    """
    if force or not (Path(folder) / marker).exists():
        return
    what = "result"
    try:  # a run folder says how its run ended; any other folder holds "a result"
        status = json.loads((Path(folder) / "summary.json").read_text())["status"]
        what = f"{status} run" if marker == "run.h5" else what
    except (OSError, ValueError, KeyError, TypeError):
        what = "run" if marker == "run.h5" else what
    raise ScenarioError(f"{command}: {folder}/ already holds a {what} ({marker}); pass --force "
                        f"to overwrite or --out another folder", field="--out")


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


def _final_error_table(summaries: dict[str, dict]) -> str:
    names = list(summaries)
    width = max(12, *(len(n) for n in names))
    lines = ["final errors at t = T" + "".join(f"  {n:>{width}}" for n in names)]
    def cell(value, spec):  # a run stopped before its first sample has no numbers
        return f"  {'-':>{width}}" if value is None else f"  {value:>{width}{spec}}"

    for key in ERROR_NAMES:
        lines.append(f"  |{key}|".ljust(21) + "".join(
            cell(summaries[n]["final"][key], ".3e") for n in names))
    lines.append("  min tension (N)".ljust(21) + "".join(
        cell(None if None in summaries[n]["tension_min"] else min(summaries[n]["tension_min"]),
             ".3f") for n in names))
    lines.append("  peak |u| (N)".ljust(21) + "".join(
        cell(None if None in summaries[n]["u_peak"] else max(summaries[n]["u_peak"]), ".3f")
        for n in names))
    return "\n".join(lines)


def _simulate_quietly(scenario, **overrides):
    from twinlift.simulate import simulate

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", InitialStateProjectedWarning)
        result = simulate(scenario, **overrides)
    notes = [str(w.message) for w in caught if issubclass(w.category, InitialStateProjectedWarning)]
    from twinlift.errors import StepSizeWarning

    for w in caught:  # a step beyond the stability estimate is said even with --quiet
        if issubclass(w.category, StepSizeWarning):
            print(f"twinlift: warning: {w.message}", file=sys.stderr)
    return result, notes


def cmd_reproduce(args) -> int:
    from twinlift.scenario import Scenario

    presets = ("paper", "paper-physical")
    status = EXIT_OK
    for preset in presets:
        refuse_overwrite("reproduce", args.out / preset, "run.h5", args.force)
    results = {}
    for preset in presets:
        result, notes = _simulate_quietly(Scenario.preset(preset),
                                          progress=False if args.quiet else None)
        if not args.quiet:
            for note in notes:
                print(f"[{preset}] note: {note}")
        results[preset] = result
    # the runs take milliseconds; writing the figures (matplotlib) takes seconds per preset:
    # one process per preset, as many at a time as there are cores
    formats = _figure_formats(args.pdf)
    jobs = [(results[p], args.out / p, formats) for p in presets]
    summaries = dict(zip(presets, _write_runs(jobs), strict=True))
    for preset, result in results.items():
        if not result.ok:
            print(f"[{preset}] {result.failure_message()}", file=sys.stderr)
            status = EXIT_FAILED_RUN
    print(_final_error_table(summaries))
    if not args.quiet:
        print(f"{_figures_note(formats)}, run.h5 and summary.json in {args.out}/<preset>/")
    return status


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


def _sigterm_as_ctrl_c(command):
    """Run ``command(args, received)`` with SIGTERM handled like Ctrl-C (a scheduler's time
    limit, ``kill``: save like Ctrl-C); ``received["signum"]`` is the signal that interrupted it.

    The previous SIGTERM handler is restored on return: ``main()`` called in-process (tests,
    scripts) must not leave a handler that turns a later SIGTERM into a KeyboardInterrupt in
    unrelated code (a simulation there would silently come back "interrupted"). A signal that
    arrives outside the simulation loop (loading, writing) exits ``128 + signum`` too.
    """

    def run(args) -> int:
        received = {"signum": signal.SIGINT}

        def on_sigterm(signum, frame):
            received["signum"] = signum
            raise KeyboardInterrupt

        previous = None
        if hasattr(signal, "SIGTERM") and threading.current_thread() is threading.main_thread():
            previous = (signal.signal(signal.SIGTERM, on_sigterm),)
        try:
            return command(args, received)
        except KeyboardInterrupt:
            print("twinlift: interrupted", file=sys.stderr)
            return 128 + int(received["signum"])
        finally:
            if previous is not None:  # None: a handler not set from Python; SIG_DFL is closest
                signal.signal(signal.SIGTERM,
                              signal.SIG_DFL if previous[0] is None else previous[0])

    run.__doc__, run.__name__ = command.__doc__, command.__name__
    return run


@_sigterm_as_ctrl_c
def cmd_run(args, received) -> int:
    from twinlift.scenario import Scenario, load_scenario

    if (args.scenario is None) == (args.preset is None):
        raise ScenarioError("give either a scenario file or --preset NAME (exactly one)",
                            field="scenario")
    scenario = load_scenario(args.scenario) if args.scenario else Scenario.preset(args.preset)
    out = args.out or Path("out") / scenario.name
    refuse_overwrite("run", out, "run.h5", args.force)
    overrides = {k: getattr(args, k) for k in ("integrator", "dt", "duration", "feedforward")
                 if getattr(args, k) is not None}
    result, notes = _simulate_quietly(scenario, progress=False if args.quiet else None,
                                      **overrides)
    if not args.quiet:
        for note in notes:
            print(f"note: {note}")
    formats = () if args.no_figures else _figure_formats(args.pdf)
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
        written = f"run.h5, summary.json and {_figures_note(formats)}" if formats and \
            result.t.size > 1 else "run.h5 and summary.json (no figures)"
        print(f"{written} in {out}/")
    return EXIT_OK


def cmd_scenario(args) -> int:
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
        sc = load_scenario(args.file)
        print(f"{args.file}: valid scenario {sc.name!r} ({sc.model} model, "
              f"{sc.solver.integrator}, dt = {sc.solver.dt} s, T = {sc.solver.duration} s)")
    return EXIT_OK


COMMANDS = {"reproduce": cmd_reproduce, "run": cmd_run, "scenario": cmd_scenario}

#: subcommands that live beside the code they drive: (module, add-parser function, command,
#: handler). Each handler returns the exit code and reports bad input as ScenarioError.
EXTENSIONS = [
    ("twinlift.analysis.certify", "add_certify_parser", "certify", "cmd_certify"),
    ("twinlift.analysis.certify", "add_disturb_parser", "disturb", "cmd_disturb"),
    ("twinlift.analysis.perturbation", "add_perturbation_parser", "perturbation",
     "cmd_perturbation"),
    ("twinlift.sweep", "add_sweep_parser", "sweep", "cmd_sweep"),
    ("twinlift.viz.cli_view", "add_view_parser", "view", "cmd_view"),
    ("twinlift.viz.cli_view", "add_export_parser", "export", "cmd_export"),
]
EXTENSION_HELP = {
    "certify": "Theorem 4.1/6.1 certificates for a scenario's gains (and a gain search)",
    "disturb": "ultimate error under disturbances against the Theorem 6.1 bound",
    "perturbation": "elastic -> reduced convergence study (Proposition 4.3, E27)",
    "sweep": "many randomized scenarios on all cores or a Dask cluster",
    "view": "GIF/MP4 animation and self-contained HTML 3-D replay of a run",
    "export": "CSV files of a run archive",
}


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    requested = next((a for a in argv if not a.startswith("-")), None)
    args = build_parser(requested).parse_args(argv)
    try:
        return COMMANDS[args.command](args)
    except ScenarioError as exc:
        print(f"twinlift: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("twinlift: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
