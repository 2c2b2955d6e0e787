"""The ``twinlift`` command line (the contract: README.md "Command line", docs/guide.md).

Exit codes: 0 success; 1 a simulation stopped by a fatal event (the partial result is saved and
the event printed on one line); 2 bad input (one line naming the field, the value and what is
allowed); 128 + signal after Ctrl-C or SIGTERM.

Warnings raised while a command runs are printed as one line each on standard error,
``twinlift: warning: <message>`` (``note: <message>`` for the initial-state projection), each
text once per command, never with the package's source path (:func:`one_line_warnings`).

Each command family lives in a module of this package (``run``, ``certify``, ``perturbation``,
``sweep``, ``view``) with an ``add_<command>_parser(subparsers)`` function and a
``cmd_<command>(args)`` handler returning the exit code; :data:`COMMAND_TABLE` names them. Only
the module of the command asked for is imported (the studies load SciPy's optimisers, Dask,
pandas or matplotlib), none for ``twinlift --help`` / ``--version``: the table's help strings
list every command.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import sys
import warnings
from collections.abc import Iterator, Sequence
from typing import NamedTuple

from twinlift.cli.common import EXIT_BAD_INPUT, EXIT_INTERRUPTED, warning_line
from twinlift.errors import ScenarioError


class Command(NamedTuple):
    """One subcommand: where its parser and handler live, and its line in ``twinlift --help``."""

    name: str
    module: str  #: imported only when this command runs
    add_parser: str  #: ``add_parser(subparsers)`` adds the subcommand's parser
    handler: str  #: ``handler(args) -> int`` (the exit code); ScenarioError means exit 2
    help: str


#: every subcommand, in the order of ``twinlift --help``
COMMAND_TABLE: tuple[Command, ...] = (
    Command("reproduce", "twinlift.cli.run", "add_reproduce_parser", "cmd_reproduce",
            "the paper's simulation for both presets: figures, summary.json, run.h5"),
    Command("run", "twinlift.cli.run", "add_run_parser", "cmd_run",
            "simulate a scenario file (or a preset)"),
    Command("scenario", "twinlift.cli.run", "add_scenario_parser", "cmd_scenario",
            "presets and scenario files"),
    Command("certify", "twinlift.cli.certify", "add_certify_parser", "cmd_certify",
            "Theorem 4.1/6.1 certificates for a scenario's gains (and a gain search)"),
    Command("disturb", "twinlift.cli.certify", "add_disturb_parser", "cmd_disturb",
            "ultimate error under disturbances against the Theorem 6.1 bound"),
    Command("perturbation", "twinlift.cli.perturbation", "add_perturbation_parser",
            "cmd_perturbation", "elastic -> reduced convergence study (Proposition 4.3, E27)"),
    Command("sweep", "twinlift.cli.sweep", "add_sweep_parser", "cmd_sweep",
            "many randomized scenarios on all cores or a Dask cluster"),
    Command("view", "twinlift.cli.view", "add_view_parser", "cmd_view",
            "GIF/MP4 animation and self-contained HTML 3-D replay of a run"),
    Command("export", "twinlift.cli.view", "add_export_parser", "cmd_export",
            "CSV files of a run archive"),
    Command("compare", "twinlift.cli.compare", "add_compare_parser", "cmd_compare",
            "controllers side by side: tracking, thrust, tension, robustness (docs/compare.md)"),
    Command("robustness", "twinlift.cli.robustness", "add_robustness_parser", "cmd_robustness",
            "motor lag, delay, control rate, thrust limit, noise: curves and limits"),
)


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit code 2 (its default code, kept explicit)."""

    def error(self, message: str):
        self.exit(EXIT_BAD_INPUT, f"twinlift: error: {message}\n")


def _add_command(sub, command: Command) -> None:
    """The real parser of ``command``, its handler as the ``handler`` default.

    An add function that sets no handler (``set_defaults(handler=...)``) gets the table's.
    """
    module = importlib.import_module(command.module)
    getattr(module, command.add_parser)(sub)
    parser = sub.choices[command.name]
    if parser.get_default("handler") is None:
        parser.set_defaults(handler=getattr(module, command.handler))


def build_parser(requested: str | None = None,
                 table: Sequence[Command] = COMMAND_TABLE) -> argparse.ArgumentParser:
    """A new argument parser for the commands of ``table``.

    Only ``requested`` (the subcommand about to run) gets its real parser, importing its module;
    every other command is a placeholder carrying its help line. Nothing outside the returned
    parser is changed, so parsers built one after another are independent.
    """
    parser = _Parser(prog="twinlift", description="Two quadrotors carrying a rigid rod on cables: "
                     "simulation, control and studies (Goodman & Colombo, corrected).")
    from twinlift._version import __version__

    parser.add_argument("--version", action="version", version=f"twinlift {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for command in table:
        if command.name == requested:
            _add_command(sub, command)
        else:
            sub.add_parser(command.name, help=command.help, add_help=False)
    return parser


@contextlib.contextmanager
def one_line_warnings() -> Iterator[None]:
    """While inside, every warning shown is printed as :func:`warning_line` to the current
    ``sys.stderr``, each line once (a study that runs many batches repeats none).

    ``warnings.showwarning`` and ``warnings.formatwarning`` are restored on exit, so ``main``
    called in-process leaves the interpreter as it found it.
    """
    seen: set[str] = set()

    def show(message, category, filename, lineno, file=None, line=None):
        text = warning_line(message, category)
        if text not in seen:
            seen.add(text)
            print(text, file=sys.stderr if file is None else file)

    def format_one_line(message, category, filename, lineno, line=None):
        return warning_line(message, category) + "\n"

    saved = warnings.showwarning, warnings.formatwarning
    warnings.showwarning, warnings.formatwarning = show, format_one_line
    try:
        yield
    finally:
        warnings.showwarning, warnings.formatwarning = saved


def main(argv: Sequence[str] | None = None) -> int:
    """Parse ``argv`` (default ``sys.argv[1:]``), run the subcommand; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    requested = next((a for a in argv if not a.startswith("-")), None)
    args = build_parser(requested).parse_args(argv)
    with one_line_warnings():
        try:
            return args.handler(args)
        except ScenarioError as exc:
            print(f"twinlift: error: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
        except KeyboardInterrupt:
            print("twinlift: interrupted", file=sys.stderr)
            return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
