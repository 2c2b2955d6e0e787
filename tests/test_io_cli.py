"""Run archive round trip, and the command line: outputs, exit codes, one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys
import warnings

import h5py
import numpy as np
import pytest

import twinlift as tl
from twinlift.cli import main


@pytest.fixture(scope="module")
def short_run():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        return tl.simulate(tl.Scenario.preset("paper"), duration=0.5)


def test_hdf5_round_trip_is_identical(short_run, tmp_path):
    path = short_run.save(tmp_path / "run.h5")
    back = tl.load_result(path)
    assert back.scenario == short_run.scenario
    for name in ("t", "state", "inputs", "tensions", "error_array", "reference_array"):
        np.testing.assert_array_equal(getattr(back, name), getattr(short_run, name))
    assert back.events == short_run.events and back.status == short_run.status


def test_hdf5_opens_with_plain_h5py(short_run, tmp_path):
    path = short_run.save(tmp_path / "run.h5")
    with h5py.File(path, "r") as f:
        assert f.attrs["format"] == "twinlift-run"
        assert f["t"].attrs["unit"] == "s"
        assert f["state/x_r"].shape == (short_run.t.size, 3)
        assert f["errors/e_x"].attrs["unit"] == "m"
        assert f["inputs"].shape == (short_run.t.size, 2, 3)
        assert "[params]" in f.attrs["scenario_toml"]
        np.testing.assert_array_equal(f["quad_positions"][()], short_run.quad_positions)


def test_load_result_rejects_other_files(tmp_path):
    bad = tmp_path / "x.h5"
    bad.write_bytes(b"not hdf5")
    with pytest.raises(tl.ScenarioError, match="not a readable HDF5"):
        tl.load_result(bad)


def test_cli_scenario_show_round_trips(capsys):
    assert main(["scenario", "show", "paper"]) == 0
    text = capsys.readouterr().out
    assert tl.scenario_from_toml(text) == tl.Scenario.preset("paper")


def test_cli_run_writes_outputs(tmp_path, capsys):
    scenario = tl.Scenario.preset("paper").replace({"solver.duration": 1.0}, name="short")
    path = scenario.save(tmp_path / "short.toml")
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--integrator", "rk4", "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["integrator"] == "rk4" and summary["t_final"] == pytest.approx(1.0)
    assert set(summary["final"]) == {"e_x", "e_v", "e_qr", "e_wr", "e_q1", "e_w1", "e_q2", "e_w2"}
    # the CLI writes PNG figures only (vector PDFs with --pdf, tests/test_figure_formats.py)
    assert (out / "run.h5").exists() and (out / "figure2_errors.png").exists()
    assert not list(out.glob("*.pdf"))
    assert "final errors" in capsys.readouterr().out


@pytest.mark.parametrize(("argv", "needle"), [
    (["scenario", "show", "nope"], "unknown preset 'nope'"),
    (["run", "--preset", "paper", "--dt", "-1"], "--dt"),
    (["run", "--preset", "paper", "--integrator", "leapfrog"], "--integrator"),
    (["run"], "exactly one"),
])
def test_cli_bad_input_exits_2_with_one_line(argv, needle, capsys):
    code = _exit_code(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert needle in err and len(err.splitlines()) == 1, err


@pytest.mark.parametrize(("toml_edit", "field"), [
    (("m_Q = 0.755", "m_Q = -0.755"), "params.m_Q"),
    (("dt = 0.002", "dt = 0.0"), "solver.dt"),
    (("m_Q = 0.755", "mq = 0.755"), "params.mq"),
    (("q_1 = [0.53, 0.63, -0.56]", "q_1 = [0.0, 0.0, 0.0]"), "initial.q_1"),
])
def test_cli_bad_scenario_file_names_the_key(toml_edit, field, tmp_path, capsys):
    text = tl.Scenario.preset("paper").to_toml()
    old, new = toml_edit
    assert old in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(old, new, 1))
    assert _exit_code(["run", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert field in err and len(err.splitlines()) == 1, err


def test_cli_stopped_run_exits_1_and_keeps_partial_result(tmp_path, capsys):
    # a tiny divergence limit makes the first sample "diverge": the run stops with an event
    scenario = tl.Scenario.preset("paper").replace({"solver.divergence_limit": 1e-3,
                                                    "solver.duration": 1.0})
    path = scenario.save(tmp_path / "s.toml")
    out = tmp_path / "o"
    assert main(["run", str(path), "--out", str(out), "--no-figures", "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "diverged" in err
    back = tl.load_result(out / "run.h5")
    assert back.status == "stopped" and back.t.size == 1 and back.events[-1].kind == "diverged"


def test_console_script_entry_point():
    proc = subprocess.run([sys.executable, "-m", "twinlift", "--version"], capture_output=True,
                          text=True, check=False)
    assert proc.returncode == 0 and proc.stdout.startswith("twinlift ")


def _exit_code(argv):
    try:
        return main(argv)
    except SystemExit as exc:  # argparse errors
        return exc.code


def test_full_model_archive_round_trip(tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        res = tl.simulate(tl.Scenario.preset("paper-full"), duration=0.05)
    back = tl.load_result(res.save(tmp_path / "full.h5"))
    assert back.scenario == res.scenario
    for name in ("plant_state", "applied_forces", "cables", "attitudes", "body_rates",
                 "attitude_errors"):
        np.testing.assert_array_equal(getattr(back, name), getattr(res, name))
    np.testing.assert_array_equal(back.quad_positions, res.quad_positions)


def test_reproduce_writes_both_presets_in_parallel_as_serially(tmp_path, capsys, monkeypatch):
    """`twinlift reproduce` writes the two presets' files in worker processes; every file and
    every archived array is what a serial write of the same runs gives."""
    import twinlift.cli.run as cli_run

    assert main(["reproduce", "--out", str(tmp_path / "parallel"), "--quiet"]) == 0
    table = capsys.readouterr().out
    assert "final errors at t = T" in table and "paper-physical" in table
    serial_jobs = []  # the same runs written in this process (archives only: figures are slow)
    monkeypatch.setattr(cli_run, "_write_runs", lambda jobs: serial_jobs.append(jobs) or [
        cli_run._write_run(result, out, ()) for result, out, _ in jobs])
    assert main(["reproduce", "--out", str(tmp_path / "serial"), "--quiet"]) == 0
    assert capsys.readouterr().out == table and len(serial_jobs) == 1
    for preset in ("paper", "paper-physical"):
        a, b = tmp_path / "parallel" / preset, tmp_path / "serial" / preset
        assert {"run.h5", "summary.json", "figure2_errors.png", "figure2_errors_log.png",
                "figure3_paths.png", "tensions.png"} == {p.name for p in a.iterdir()}
        assert (a / "summary.json").read_text() == (b / "summary.json").read_text()
        ra, rb = tl.load_result(a / "run.h5"), tl.load_result(b / "run.h5")
        for name in ("t", "state", "inputs", "tensions", "error_array"):
            np.testing.assert_array_equal(getattr(ra, name), getattr(rb, name))
