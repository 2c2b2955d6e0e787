"""First contact without silence (issue 25): what a new user meets first.

1. ``make demo`` works a second time (its recipe passes ``--force``);
2. one overwrite rule for every command that writes files: an existing output is refused
   (exit 2, naming it) before any work, unless ``--force``;
3. warnings are one line each (``twinlift: warning: ...``, ``note: ...``), never a path into
   the package, and a note is not repeated by a study that runs many batches;
4. small things: LICENSE and CITATION.cff, ``sweep --preset``, "did you mean" for preset
   names, no ``%%`` in any ``--help``, no commit hashes in README.md.
"""

from __future__ import annotations

import re
import shlex
import warnings
from pathlib import Path

import pytest

import twinlift as tl
from twinlift.cli import COMMAND_TABLE, build_parser, main

ROOT = Path(__file__).resolve().parents[1]


def _exit_code(argv) -> int:
    try:
        return main(argv)
    except SystemExit as exc:  # argparse errors
        return exc.code


def _err_lines(capsys) -> list[str]:
    return capsys.readouterr().err.strip().splitlines()


def _short(name="short", duration=0.1, **changes):
    return tl.Scenario.preset("paper").replace({"solver.duration": duration, **changes},
                                               name=name)


@pytest.fixture(autouse=True)
def _quiet_projection():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        yield


# ------------------------------------------------------------------------------------------------
# 1. make demo twice
# ------------------------------------------------------------------------------------------------


def _demo_recipe() -> list[str]:
    """The command lines of the Makefile's ``demo`` target."""
    lines = (ROOT / "Makefile").read_text().splitlines()
    start = next(k for k, line in enumerate(lines) if line.startswith("demo:"))
    recipe = []
    for line in lines[start + 1:]:
        if not line.startswith("\t"):
            break
        recipe.append(line.strip())
    return recipe


def test_make_demo_runs_twice_into_its_folder(tmp_path, capsys, monkeypatch):
    """The demo recipe's command, run twice against one folder: both exit 0 (the first
    `make demo` writes out/reproduce, the second overwrites it). The figures are left out to
    keep the test cheap; the archives and summaries are written both times."""
    import twinlift.cli.run as cli_run

    (command,) = _demo_recipe()
    argv = shlex.split(command)
    assert argv[0] == "$(BIN)/twinlift" and argv[1] == "reproduce" and "--force" in argv
    out = tmp_path / "reproduce"
    argv[argv.index("--out") + 1] = str(out)
    monkeypatch.setattr(cli_run, "_write_runs", lambda jobs: [
        cli_run._write_run(result, folder, ()) for result, folder, _ in jobs])
    assert main(argv[1:]) == 0
    first = (out / "paper" / "summary.json").read_text()
    assert main(argv[1:]) == 0  # the second `make demo`
    assert (out / "paper" / "summary.json").read_text() == first
    assert "final errors at t = T" in capsys.readouterr().out
    # without the recipe's --force the second run would be refused
    assert main([a for a in argv[1:] if a != "--force"]) == 2
    assert "--force" in _err_lines(capsys)[-1]


# ------------------------------------------------------------------------------------------------
# 2. one overwrite rule
# ------------------------------------------------------------------------------------------------


class _Reached(Exception):
    """Raised by a stand-in for a command's work: the overwrite check let the command through."""


def _reached(*args, **kwargs):
    raise _Reached


#: command -> (where its work starts, to be replaced by _reached), the existing output it must
#: not overwrite, the argv (``{out}``: the output folder or file), the text the refusal names
_GATES = {
    "run": ("twinlift.cli.run.simulate_quietly", "o/run.h5",
            ["run", "--preset", "paper", "--out", "{out}"], "run.h5"),
    "reproduce": ("twinlift.cli.run.simulate_quietly", "o/paper/run.h5",
                  ["reproduce", "--out", "{out}"], "run.h5"),
    "certify": ("twinlift.cli.certify.certify", "report.json",
                ["certify", "--preset", "paper", "--json", "{out}"], "report.json"),
    "disturb": ("twinlift.cli.certify.disturbance_study", "o/disturbance_study.json",
                ["disturb", "--preset", "paper", "--levels", "0.1", "--out", "{out}"],
                "disturbance_study.json"),
    "perturbation": ("twinlift.cli.perturbation.run_perturbation_study", "o/perturbation.json",
                     ["perturbation", "--eps", "0.1", "--out", "{out}"], "perturbation.json"),
    "robustness": ("twinlift.cli.robustness.robustness_study", "o/robustness.json",
                   ["robustness", "--preset", "paper", "--out", "{out}"], "robustness.json"),
    "compare": ("twinlift.analysis.compare.run_comparison", "o/compare.json",
                ["compare", "paper", "--out", "{out}"], "compare.json"),
    "view --gif": ("twinlift.result.load_result", "a.gif",
                   ["view", "run.h5", "--gif", "{out}"], "a.gif"),
    "view --html": ("twinlift.result.load_result", "a.html",
                    ["view", "run.h5", "--gif", "new.gif", "--html", "{out}"], "a.html"),
    "view --mp4": ("twinlift.result.load_result", "a.mp4",
                   ["view", "run.h5", "--mp4", "{out}"], "a.mp4"),
    "view (default files)": ("twinlift.result.load_result", "run.gif", ["view", "run.h5"],
                             "run.gif"),
    "export": ("twinlift.export.export_csv", "csv/events.csv",
               ["export", "run.h5", "--csv", "{out}"], "events.csv"),
}


@pytest.mark.parametrize("command", list(_GATES))
def test_every_writing_command_refuses_an_existing_output_unless_force(command, tmp_path, capsys,
                                                                       monkeypatch):
    """Exit 2 naming the output, before any work (the stand-in for the work is not reached);
    with --force the command goes on to its work."""
    target, existing, argv, named = _GATES[command]
    module, name = target.rsplit(".", 1)
    monkeypatch.setattr(f"{module}.{name}", _reached)
    monkeypatch.chdir(tmp_path)
    path = tmp_path / existing
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(b"earlier result")
    out = str(tmp_path / Path(existing).parts[0]) if "/" in existing else str(path)
    argv = [a.replace("{out}", out) for a in argv]
    assert _exit_code(argv) == 2
    (line,) = _err_lines(capsys)
    assert line.startswith(f"twinlift: error: {command.split()[0]}: ") and named in line
    assert "--force" in line
    assert path.read_bytes() == b"earlier result"
    with pytest.raises(_Reached):
        main([*argv, "--force"])


def test_view_and_export_refuse_then_overwrite_with_force(tmp_path, capsys):
    """The real commands on a short run: a second `view` / `export` into the same files is
    refused and changes nothing; with --force it writes them again."""
    archive = _short(duration=0.2).save(tmp_path / "s.toml")
    assert main(["run", str(archive), "--out", str(tmp_path / "r"), "--no-figures",
                 "--quiet"]) == 0
    run = str(tmp_path / "r" / "run.h5")
    gif = tmp_path / "a.gif"
    view = ["view", run, "--gif", str(gif), "--fps", "2", "--max-frames", "2"]
    assert main(view) == 0
    before = gif.stat().st_mtime_ns
    assert main(view) == 2
    assert f"view: {gif} already exists; pass --force" in _err_lines(capsys)[-1]
    assert gif.stat().st_mtime_ns == before
    assert main([*view, "--force"]) == 0
    csv = tmp_path / "csv"
    export = ["export", run, "--csv", str(csv)]
    assert main(export) == 0
    assert main(export) == 2
    assert _err_lines(capsys)[-1] == (
        f"twinlift: error: export: {csv}/ already holds a result (states.csv); pass --force to "
        f"overwrite or --csv another folder")
    assert main([*export, "--force"]) == 0
    assert "wrote 7 files" in capsys.readouterr().out


# ------------------------------------------------------------------------------------------------
# 3. warnings: one line each, no package paths
# ------------------------------------------------------------------------------------------------

_PACKAGE_PATH = re.compile(r"twinlift[/\\][\w/\\]*\.py:")


def _assert_clean(err: str) -> list[str]:
    assert not _PACKAGE_PATH.search(err), err
    lines = [line for line in err.splitlines() if "warning" in line.lower() or "note:" in line]
    for line in lines:
        assert line.startswith(("twinlift: warning: ", "note: ")), line
    return lines


def test_a_step_beyond_the_estimate_is_one_line_without_paths(tmp_path, capsys):
    assert main(["run", "--preset", "paper", "--dt", "0.5", "--duration", "2", "--out",
                 str(tmp_path / "big"), "--no-figures", "--quiet"]) == 1
    lines = _assert_clean(capsys.readouterr().err)
    assert [line for line in lines if "solver.dt = 0.5 s exceeds" in line] == [lines[0]]
    # the same warning from a batch (raised inside the package, shown by the CLI's hook)
    path = _short(duration=2.0, **{"solver.dt": 0.5}).save(tmp_path / "big.toml")
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        assert main(["sweep", str(path), "--replicates", "--samples", "2", "--out",
                     str(tmp_path / "sw"), "--no-figures", "--quiet"]) == 0
    lines = _assert_clean(capsys.readouterr().err)
    assert len([line for line in lines if "solver.dt = 0.5 s exceeds" in line]) == 1, lines


def test_a_study_of_many_batches_notes_the_projection_once(tmp_path, capsys):
    """`twinlift robustness` runs several batches of the paper's (off-manifold) start: the
    projection note comes once, as one line, with no source path of the package."""
    with warnings.catch_warnings():
        warnings.simplefilter("always")  # as a fresh process would show them, every one
        assert main(["robustness", "--preset", "paper", "--knobs", "delay,noise", "--points",
                     "3", "--seeds", "2", "--duration", "1", "--out", str(tmp_path / "rb")]) == 0
    lines = _assert_clean(capsys.readouterr().err)
    assert len([line for line in lines if "off the manifold" in line]) == 1, lines


def test_warnings_from_anywhere_print_as_one_line_and_the_hook_is_restored(capsys,
                                                                           monkeypatch):
    import twinlift.cli.run as cli_run

    def noisy(args):
        warnings.warn("first line\n  second line", UserWarning, stacklevel=1)
        warnings.warn("first line\n  second line", UserWarning, stacklevel=1)
        return 0

    show, formatting = warnings.showwarning, warnings.formatwarning
    monkeypatch.setattr(cli_run, "cmd_scenario", noisy)
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        assert main(["scenario", "list"]) == 0
    assert capsys.readouterr().err == "twinlift: warning: first line second line\n"
    assert (warnings.showwarning, warnings.formatwarning) == (show, formatting)


# ------------------------------------------------------------------------------------------------
# 4. small things
# ------------------------------------------------------------------------------------------------


def test_license_and_citation():
    import yaml  # a dependency of dask

    license_text = (ROOT / "LICENSE").read_text()
    assert license_text.startswith("MIT License") and "the twinlift authors" in license_text
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert cff["cff-version"] == "1.2.0" and cff["title"] == "twinlift"
    assert cff["version"] == tl.__version__
    assert cff["license"] == "MIT"
    (paper,) = cff["references"]
    assert paper["title"] == ("Geometric Control of two Quadrotors Carrying a Rigid Rod with "
                              "Elastic Cables")
    assert [a["family-names"] for a in paper["authors"]] == ["Goodman", "Colombo"]


def test_sweep_takes_a_preset_like_run(tmp_path, capsys):
    out = tmp_path / "sw"
    argv = ["sweep", "--preset", "paper", "--replicates", "--samples", "2", "--out", str(out),
            "--no-figures", "--quiet"]
    assert main(argv) == 0
    assert "2 of 2 samples" in capsys.readouterr().out and (out / "sweep.h5").exists()
    # a preset has no [sweep] table: without --replicates the usual refusal
    assert main(["sweep", "--preset", "paper", "--out", str(tmp_path / "b"), "--quiet"]) == 2
    assert "no [sweep] table" in _err_lines(capsys)[-1]
    path = _short().save(tmp_path / "s.toml")
    for argv in (["sweep", str(path), "--preset", "paper"], ["sweep"]):
        assert main([*argv, "--out", str(tmp_path / "c"), "--quiet"]) == 2
        assert "exactly one" in _err_lines(capsys)[-1]
    assert not (tmp_path / "b").exists() and not (tmp_path / "c").exists()


_PRESET_ERROR = ("unknown preset 'papr' (did you mean 'paper'?); allowed: paper, paper-full, "
                 "paper-physical, paper-realistic")


@pytest.mark.parametrize("argv", [
    ["run", "--preset", "papr"],
    ["scenario", "show", "papr"],
    ["sweep", "--preset", "papr", "--replicates"],
    ["certify", "--preset", "papr"],
    ["disturb", "--preset", "papr", "--levels", "0.1"],
    ["robustness", "--preset", "papr"],
])
def test_a_mistyped_preset_gets_a_did_you_mean(argv, tmp_path, capsys):
    assert main([*argv, *(["--out", str(tmp_path / "o")] if argv[0] in (
        "run", "sweep", "disturb", "robustness") else [])]) == 2
    assert _err_lines(capsys) == [f"twinlift: error: {_PRESET_ERROR}"]


def test_a_mistyped_preset_in_python():
    with pytest.raises(tl.ScenarioError) as exc:
        tl.Scenario.preset("papr")
    assert str(exc.value) == _PRESET_ERROR and exc.value.field == "preset"
    with pytest.raises(tl.ScenarioError, match=r"unknown preset 'xyzzy'; allowed: paper, "):
        tl.Scenario.preset("xyzzy")  # nothing close: no hint
    pytest.importorskip("gymnasium")
    from twinlift.gym.env import resolve_scenario

    with pytest.raises(tl.ScenarioError, match=re.escape(_PRESET_ERROR)):
        resolve_scenario("papr")


def _helps(parser, name="twinlift"):
    """(command, help text) of ``parser`` and every real subparser below it."""
    import argparse

    yield name, parser.format_help()
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub, p in action.choices.items():
                if p.add_help:  # the placeholders of the commands not built have no help
                    yield from _helps(p, f"{name} {sub}")


def test_no_help_shows_a_doubled_percent():
    texts = dict(kv for command in COMMAND_TABLE for kv in _helps(build_parser(command.name)))
    assert {f"twinlift {c.name}" for c in COMMAND_TABLE} <= set(texts)
    assert "twinlift scenario show" in texts
    assert [name for name, text in texts.items() if "%%" in text] == []
    assert "+-30 % on the plant" in " ".join(texts["twinlift compare"].split())


def test_the_residual_action_limit_is_one_hover_thrust():
    pytest.importorskip("gymnasium")
    from twinlift.gym.env import Setup

    residual, thrust = Setup("paper", action="residual"), Setup("paper", action="thrust")
    assert residual.limit == residual.hover == pytest.approx(9.86, abs=0.005)
    assert thrust.limit == pytest.approx(6 * thrust.hover) and round(thrust.limit, 1) == 59.2
    row = next(line for line in (ROOT / "docs" / "gym.md").read_text().splitlines()
               if line.startswith("| `action_limit` |"))
    assert "1 hover thrust (`residual`)" in row and "9.86 N" in row and "59.2 N" in row


_COMMIT_HASH = re.compile(r"(?<![\w.-])(?=[0-9a-f]*[a-f])(?=[0-9a-f]*[0-9])[0-9a-f]{7,40}(?![\w-])")


def test_the_commit_hash_pattern():
    assert _COMMIT_HASH.findall("at 8dfc8c1 and f73d82b (a1b2c3d4e5f6a7b8c9d0)") == [
        "8dfc8c1", "f73d82b", "a1b2c3d4e5f6a7b8c9d0"]
    assert not _COMMIT_HASH.findall("10000000 samples, e_x 1.690e-03, defaced, x_r_1234abcd")


def test_readme_carries_no_commit_hashes():
    """README.md is the first page a user reads: measurements and their commits live in
    docs/changelog.md."""
    assert _COMMIT_HASH.findall((ROOT / "README.md").read_text()) == []
    assert _COMMIT_HASH.findall((ROOT / "docs" / "changelog.md").read_text())  # moved, kept
