"""What every ``twinlift`` command shares: exit codes, ``--force``, figure formats, quiet runs.

Light on purpose: :mod:`twinlift.cli.run` imports it to build ``twinlift run --help``, which
must load no NumPy, SciPy or matplotlib (tests/test_startup.py).
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
import warnings
from collections.abc import Sequence
from pathlib import Path

from twinlift.errors import InitialStateProjectedWarning, ScenarioError

EXIT_OK = 0
EXIT_FAILED_RUN = 1
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130  # the shell's convention for SIGINT


def add_force_option(p: argparse.ArgumentParser, what: str = "the result already in the "
                     "output folder") -> None:
    """``--force``: the only way to overwrite the output of an earlier run (``what``: the help
    line's object, e.g. ``"existing output files"``)."""
    p.add_argument("--force", action="store_true", help=f"overwrite {what}")


def refuse_overwrite(command: str, folder: Path, marker: str | Sequence[str], force: bool,
                     option: str = "--out") -> None:
    """Raise :class:`ScenarioError` (exit 2) if ``folder/marker`` exists and not ``force``.

    ``marker`` is the file a finished command leaves (``run.h5``, ``disturbance_study.json``),
    or several such files (the first one found is named); ``option`` the command's option for
    the folder (``--out``, ``--csv``). Called before any work, so a refused command changes
    nothing.
    """
    markers = (marker,) if isinstance(marker, str) else tuple(marker)
    found = next((m for m in markers if (Path(folder) / m).exists()), None)
    if force or found is None:
        return
    what = "result"
    try:  # a run folder says how its run ended; any other folder holds "a result"
        status = json.loads((Path(folder) / "summary.json").read_text())["status"]
        what = f"{status} run" if found == "run.h5" else what
    except (OSError, ValueError, KeyError, TypeError):
        what = "run" if found == "run.h5" else what
    raise ScenarioError(f"{command}: {folder}/ already holds a {what} ({found}); pass --force "
                        f"to overwrite or {option} another folder", field=option)


def refuse_overwrite_file(command: str, path: Path, force: bool, option: str) -> None:
    """Raise :class:`ScenarioError` (exit 2) if the output file ``path`` (given with
    ``option``, e.g. ``--gif``) exists and not ``force``; called before any work."""
    if force or not Path(path).exists():
        return
    raise ScenarioError(f"{command}: {path} already exists; pass --force to overwrite it or "
                        f"{option} another file", field=option)


def add_pdf_option(p) -> None:
    """``--pdf``: vector PDFs besides the PNG figures (``p``: a parser or an argument group)."""
    p.add_argument("--pdf", action="store_true",
                   help="also write every figure as a vector PDF (default: PNG only, 150 dpi; "
                   "PDFs take about as long again)")


def figure_formats(pdf: bool) -> tuple[str, ...]:
    """The figure formats the CLI writes: PNG, and PDF with ``--pdf``."""
    return ("png", "pdf") if pdf else ("png",)


def figures_note(formats: Sequence[str]) -> str:
    """``figures (PNG)`` or ``figures (PNG and PDF)`` for the closing line of a command."""
    return "figures (" + " and ".join(f.upper() for f in formats) + ")"


def warning_line(message: Warning | str, category: type[Warning]) -> str:
    """The one line the CLI prints for a warning: ``twinlift: warning: <message>``, or
    ``note: <message>`` for :class:`~twinlift.errors.InitialStateProjectedWarning`; white space
    (newlines too) collapsed, no source path."""
    text = " ".join(str(message).split())
    if issubclass(category, InitialStateProjectedWarning):
        return f"note: {text}"
    return f"twinlift: warning: {text}"


def notes_and_warnings(caught) -> list[str]:
    """The initial-state projection notes among recorded warnings (``catch_warnings(record=
    True)``), each text once; every other warning is printed to stderr at once as its
    :func:`warning_line` (even with ``--quiet``), each text once."""
    notes, shown = [], set()
    for w in caught:
        if issubclass(w.category, InitialStateProjectedWarning):
            if str(w.message) not in notes:
                notes.append(str(w.message))
        elif (line := warning_line(w.message, w.category)) not in shown:
            shown.add(line)
            print(line, file=sys.stderr)
    return notes


def simulate_quietly(scenario, **overrides):
    """``simulate(scenario, **overrides)`` and the initial-state projection notes (strings).

    Every other warning (a step beyond the stability estimate, say) is printed to stderr at
    once as one line, even with ``--quiet``.
    """
    from twinlift.simulate import simulate

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", InitialStateProjectedWarning)
        result = simulate(scenario, **overrides)
    return result, notes_and_warnings(caught)


def sigterm_as_ctrl_c(command):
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


def scenario_of(args):
    """The scenario of ``args.scenario`` (a file) or ``args.preset``; exactly one is given.

    Raises :class:`ScenarioError` (``field="scenario"``) when both or neither are.
    """
    from twinlift.scenario import Scenario, load_scenario

    if (args.scenario is None) == (args.preset is None):
        raise ScenarioError("give either a scenario file or --preset NAME (exactly one)",
                            field="scenario")
    return load_scenario(args.scenario) if args.scenario is not None \
        else Scenario.preset(args.preset)
