"""The ``twinlift.cli`` package: a constant command table, no module-level registry.

Every command's parser and handler come from the module its :data:`COMMAND_TABLE` row names;
building a parser changes nothing outside the parser, so ``main`` can run one command after
another in one process.
"""

from __future__ import annotations

import importlib
import sys
import types

import pytest

import twinlift.cli as cli
from twinlift.cli import COMMAND_TABLE, Command, build_parser, main


def _globals_snapshot() -> dict[str, object]:
    """``twinlift.cli``'s globals except its submodules (importing one adds an attribute)."""
    return {k: v for k, v in vars(cli).items() if not isinstance(v, types.ModuleType)}


def test_the_package_holds_no_mutable_registry():
    assert not hasattr(cli, "COMMANDS")
    assert isinstance(COMMAND_TABLE, tuple)
    mutable = {k for k, v in _globals_snapshot().items()
               if not k.startswith("__") and isinstance(v, (dict, list, set))}
    assert mutable == set()


def test_main_runs_two_commands_in_one_process_and_leaves_no_state(tmp_path, capsys):
    before = _globals_snapshot()
    assert main(["scenario", "list"]) == 0
    assert "paper" in capsys.readouterr().out
    path = tmp_path / "paper.toml"
    assert main(["scenario", "show", "paper"]) == 0
    path.write_text(capsys.readouterr().out)
    # a different command next: its parser is built afresh, the first one's is gone
    assert main(["export", str(tmp_path / "missing.h5"), "--csv", str(tmp_path / "c")]) == 2
    assert "missing.h5" in capsys.readouterr().err
    assert main(["scenario", "check", str(path)]) == 0
    assert "valid scenario 'paper'" in capsys.readouterr().out
    after = _globals_snapshot()
    assert after.keys() == before.keys()
    assert all(after[k] is before[k] for k in before)


def test_each_parser_knows_only_the_command_it_was_built_for():
    run_args = build_parser("run").parse_args(["run", "--preset", "paper"])
    assert run_args.handler.__name__ == "cmd_run"
    export_args = build_parser("export").parse_args(["export", "r.h5", "--csv", "d"])
    assert export_args.handler.__name__ == "cmd_export"
    # the parser built for `run` has not learnt `export`'s options since
    with pytest.raises(SystemExit) as exc:
        build_parser("run").parse_args(["export", "r.h5", "--csv", "d"])
    assert exc.value.code == 2


@pytest.mark.parametrize("command", COMMAND_TABLE, ids=lambda c: c.name)
def test_every_row_names_an_add_function_that_sets_the_rows_handler(command):
    module = importlib.import_module(command.module)
    parser = build_parser(command.name)
    sub = next(a for a in parser._actions if a.dest == "command")
    assert sub.choices[command.name].get_default("handler") is getattr(module, command.handler)


def test_help_lists_every_row_without_importing_its_module(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    for command in COMMAND_TABLE:
        assert command.name in text and " ".join(command.help.split()) in text


def test_a_row_whose_add_function_sets_no_handler_gets_the_named_one(monkeypatch, capsys):
    """The convention of a module added later (``twinlift.cli.compare``: ``add_compare_parser``,
    ``cmd_compare``): the table's handler name is used when the parser sets none."""
    module = types.ModuleType("twinlift_test_fake_command")

    def add_fake_parser(subparsers):
        subparsers.add_parser("fake", help="a fake").add_argument("--n", type=int, default=1)

    def cmd_fake(args):
        print(f"fake {args.n}")
        return 7

    module.add_fake_parser, module.cmd_fake = add_fake_parser, cmd_fake
    monkeypatch.setitem(sys.modules, module.__name__, module)
    table = (*COMMAND_TABLE,
             Command("fake", module.__name__, "add_fake_parser", "cmd_fake", "a fake"))
    args = build_parser("fake", table).parse_args(["fake", "--n", "3"])
    assert args.handler(args) == 7
    assert capsys.readouterr().out == "fake 3\n"
    # and the table in use is untouched
    assert "fake" not in {c.name for c in COMMAND_TABLE}
