"""twinlift sweep: engines agree, chunks are exactly-once, resume and Ctrl-C keep the work.

The Dask tests run a LocalCluster of 2 worker processes on the loopback interface only.
"""

from __future__ import annotations

import fnmatch
import json
import math
import os
import signal
import threading
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import twinlift as tl
from twinlift import batch, sweep
from twinlift.cli import main
from twinlift.cli.common import EXIT_INTERRUPTED
from twinlift.io import tables
from twinlift.layout import ERROR_NAMES


@pytest.fixture(autouse=True)
def _quiet_projection():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        yield


#: bound (s) of every wait on a child process or a worker: reached only when something is broken
CHILD_WAIT = 600

SWEEP_TABLE = {
    "samples": 24, "seed": 4, "method": "lhs", "chunk_size": 5, "window": 0.1, "tolerance": 0.5,
    "params": {"m_r": {"distribution": "uniform", "low": -0.3, "high": 0.3, "relative": True}},
    "gains": {"k_x": {"distribution": "normal", "std": 1.0, "low": -3.0}},
    "initial": {"cable_angle": 0.6, "position_offset": 0.3},
}


def _scenario(duration=0.3, **sweep_changes):
    return tl.Scenario.preset("paper").replace(
        {"solver.duration": duration}, sweep={**SWEEP_TABLE, **sweep_changes})


def _metrics(table):
    return table[list(batch.METRIC_COLUMNS)]


@pytest.fixture(scope="module")
def in_process(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "in-process"
    return sweep.run_sweep(_scenario(), out=out, progress=False)


def test_in_process_sweep_writes_everything(in_process):
    out = in_process.out
    assert in_process.status == "completed" and len(in_process.table) == 24
    table, attrs = sweep.load_sweep(out)
    pd.testing.assert_frame_equal(table, in_process.table, check_exact=True)
    assert attrs["status"] == "completed" and attrs["samples"] == 24
    summary = json.loads((out / "sweep.json").read_text())
    assert summary["samples_done"] == 24 and 0.0 <= summary["fraction_converged"] <= 1.0
    # the verdict, with its Wilson interval and the count of each failed criterion
    success = table["success"].to_numpy(bool)
    assert summary["n_success"] == int(success.sum())
    lo, hi = summary["success_interval"]
    assert lo <= summary["fraction_success"] <= hi
    assert sum(summary["failures"].values()) >= int((~success).sum())
    lo, hi = summary["converged_interval"]
    assert lo <= summary["fraction_converged"] <= hi
    q = summary["final_error_quantiles"]["e_x"]
    low, high = q["q50_interval"]
    assert low <= q["q50"] <= high
    assert set(summary["final_error_quantiles"]) == set(ERROR_NAMES)
    assert len(summary["worst"]) == 5
    for name in ("convergence_vs_cable_angle.png", "convergence_vs_parameter.png",
                 "settling_times.png"):
        assert (out / name).stat().st_size > 0
    # the table equals simulate_batch on the stored samples, and the samples equal a fresh draw
    samples = tables.read_samples(out / "samples.h5")
    pd.testing.assert_frame_equal(
        samples, tl.sampling.draw_samples(_scenario().sweep, scenario=_scenario()),
        check_exact=True)
    direct = batch.simulate_batch(_scenario(), samples)
    pd.testing.assert_frame_equal(direct, table, check_exact=True)


def _replayed_metrics(row, summary):
    """(sweep table, simulate summary) pairs of every metric both report."""
    pairs = [(row[f"final.{e}"], summary["final"][e]) for e in ERROR_NAMES]
    pairs += [(row[f"max.{e}"], summary["max"][e]) for e in ERROR_NAMES]
    pairs += [(row["tension_min.T1"], summary["tension_min"][0]),
              (row["tension_min.T2"], summary["tension_min"][1]),
              (row["u_peak.u1"], summary["u_peak"][0]), (row["u_peak.u2"], summary["u_peak"][1])]
    return pairs


def test_worst_cases_rerun_alone(in_process, tmp_path):
    """The sweep perturbs the plant's m_r only (a plant-controller mismatch): each worst case
    is written with [controller.params] and ``twinlift run`` replays its metrics bit for bit."""
    worst = json.loads((in_process.out / "sweep.json").read_text())["worst"]
    order = sweep.worst_order(in_process.table)
    assert [w["sample"] for w in worst] == [int(in_process.table.index[p]) for p in order[:5]]
    for entry in worst:
        assert entry["reproducible_with_run"], entry
        path = in_process.out / entry["scenario_toml"]
        one = tl.load_scenario(path)
        row = in_process.table.loc[entry["sample"]]
        nominal = tl.Scenario.preset("paper").params
        assert one.params.m_r == row["params.m_r"] != nominal.m_r
        assert one.mismatched and one.controller_params.m_r == nominal.m_r  # as in the batch
        assert one.controller_params.rod_inertia == nominal.rod_inertia
        out = tmp_path / f"replay-{entry['sample']}"
        assert main(["run", str(path), "--out", str(out), "--no-figures", "--quiet"]) == 0
        summary = json.loads((out / "summary.json").read_text())
        for in_table, replayed in _replayed_metrics(row, summary):
            assert in_table == replayed, (entry["sample"], in_table, replayed)
        assert row["settling_time"] == summary["settling_time"] or (
            math.isnan(row["settling_time"]) and summary["settling_time"] is None)


def test_chunk_size_and_seed(in_process, tmp_path):
    other = sweep.run_sweep(_scenario(), out=tmp_path / "c7", chunk_size=7, progress=False,
                            figures=False)
    pd.testing.assert_frame_equal(other.table, in_process.table, check_exact=True)
    assert other.summary["chunks_total"] == 4
    reseeded = sweep.run_sweep(_scenario(), out=tmp_path / "s5", seed=5, progress=False,
                               figures=False, worst=0)
    assert not np.any(reseeded.table["params.m_r"].to_numpy()
                      == in_process.table["params.m_r"].to_numpy())
    assert not reseeded.table["final.e_x"].equals(in_process.table["final.e_x"])


def test_resume_after_ctrl_c_redoes_no_finished_chunk(in_process, tmp_path, monkeypatch):
    calls = []
    real = sweep.run_chunk

    def interrupted_on_third(problem, samples, *args, **kwargs):
        calls.append(int(samples.index[0]))
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(problem, samples, *args, **kwargs)

    monkeypatch.setattr(sweep, "run_chunk", interrupted_on_third)
    out = tmp_path / "resumable"
    first = sweep.run_sweep(_scenario(), out=out, progress=False, figures=False)
    assert first.status == "interrupted" and first.chunks_run == [0, 1]
    partial, attrs = sweep.load_sweep(out)
    assert attrs["status"] == "partial" and list(partial.index) == list(range(10))
    assert json.loads((out / "sweep.json").read_text())["status"] == "interrupted"
    with pytest.raises(tl.ScenarioError, match="--resume"):
        sweep.run_sweep(_scenario(), out=out, progress=False)
    with pytest.raises(tl.ScenarioError, match="differs in seed"):
        sweep.run_sweep(_scenario(), out=out, seed=9, resume=True, progress=False)

    calls.clear()
    monkeypatch.setattr(sweep, "run_chunk", lambda *a, **k: (calls.append(1), real(*a, **k))[1])
    second = sweep.run_sweep(_scenario(), out=out, resume=True, progress=False, figures=False)
    assert second.status == "completed"
    assert second.chunks_reused == [0, 1] and second.chunks_run == [2, 3, 4] and len(calls) == 3
    pd.testing.assert_frame_equal(second.table, in_process.table, check_exact=True)
    third = sweep.run_sweep(_scenario(), out=out, resume=True, progress=False, figures=False)
    assert third.chunks_run == [] and len(calls) == 3


# ---------------------------------------------------------------------------------------------
# Dask
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    import logging

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None,
                                  silence_logs=logging.ERROR,
                                  env={"NUMBA_NUM_THREADS": "1"}) as cl, \
            distributed.Client(cl) as client:
        yield client


def test_local_cluster_gives_the_same_table(in_process, cluster, tmp_path):
    on_dask = sweep.run_sweep(_scenario(), out=tmp_path / "dask", client=cluster,
                              progress=False, figures=False)
    pd.testing.assert_frame_equal(on_dask.table, in_process.table, check_exact=True)
    on_dask_7 = sweep.run_sweep(_scenario(), out=tmp_path / "dask7", client=cluster,
                                chunk_size=7, progress=False, figures=False)
    pd.testing.assert_frame_equal(on_dask_7.table, in_process.table, check_exact=True)


def test_a_worker_killed_mid_run_still_gives_every_sample_once(cluster, tmp_path,
                                                              monkeypatch):
    distributed = pytest.importorskip("distributed")
    sc = _scenario(duration=1.0, samples=120, chunk_size=6)
    expected = batch.simulate_batch(sc, tl.sampling.draw_samples(sc.sweep, scenario=sc))
    out = tmp_path / "killed"
    token = os.urandom(6).hex()
    started_name, killed_name = f"twinlift-test-started-{token}", f"twinlift-test-killed-{token}"
    started, killed = distributed.Queue(started_name), distributed.Event(killed_name)

    def chunk_10_waits_to_be_killed(problem, samples, parallel=None, threads=None):
        # runs on a worker (pickled by value): chunk 10 reports its worker's pid and waits
        # there until the test has killed that worker; its retry runs normally
        import os

        import distributed

        from twinlift import sweep

        if int(samples.index[0]) == 60 and not distributed.Event(killed_name).is_set():
            distributed.Queue(started_name).put(os.getpid())
            distributed.Event(killed_name).wait(CHILD_WAIT)
        return sweep.run_chunk(problem, samples, parallel, threads)

    monkeypatch.setattr(sweep, "run_chunk", chunk_10_waits_to_be_killed)
    result = {}

    def run():
        result["outcome"] = sweep.run_sweep(sc, out=out, client=cluster, progress=False,
                                            figures=False, worst=0)

    thread = threading.Thread(target=run)
    thread.start()
    try:
        pid = started.get(timeout=CHILD_WAIT)  # chunk 10 is running on that worker
        os.kill(pid, signal.SIGKILL)  # the nanny restarts it; its chunks are rescheduled
    finally:
        killed.set()  # only now: the killed chunk cannot have finished before the kill
        thread.join(CHILD_WAIT)
    assert not thread.is_alive(), f"the sweep did not finish within {CHILD_WAIT} s"
    outcome = result["outcome"]
    assert outcome.status == "completed"
    table = outcome.table
    assert list(table.index) == list(range(120))  # every sample, once, in order
    assert sorted(outcome.chunks_run) == list(range(20))
    pd.testing.assert_frame_equal(table[expected.columns], expected, check_exact=True)
    cluster.wait_for_workers(2, timeout=CHILD_WAIT)


# ---------------------------------------------------------------------------------------------
# command line
# ---------------------------------------------------------------------------------------------


def _cli(argv):
    return main(["sweep", *map(str, argv)])


def test_cli_exit_codes(tmp_path, capsys, monkeypatch):
    path = tmp_path / "s.toml"
    _scenario(samples=6, chunk_size=3).save(path)
    assert _cli([path, "--out", tmp_path / "o", "--quiet", "--no-figures"]) == 0
    assert "6 of 6 samples" in capsys.readouterr().out
    assert (tmp_path / "o" / "sweep.h5").exists()
    assert _cli([tmp_path / "missing.toml", "--out", tmp_path / "m"]) == 2
    assert "cannot read scenario file" in capsys.readouterr().err
    assert _cli([path, "--out", tmp_path / "o", "--quiet"]) == 2  # exists, no --resume
    assert _cli([path, "--out", tmp_path / "o", "--quiet", "--resume"]) == 0
    assert _cli([path, "--out", tmp_path / "w", "--workers", "2", "--scheduler",
                 "tcp://127.0.0.1:1"]) == 2
    bad = tmp_path / "bad.toml"
    bad.write_text(path.read_text().replace('method = "lhs"', 'method = "sobol"'))
    assert _cli([bad, "--out", tmp_path / "b"]) == 2
    assert "sweep.method" in capsys.readouterr().err

    def unreachable(*args, **kwargs):
        return real(*args, **{**kwargs, "connect_timeout": 1.0})

    real = sweep.run_sweep
    monkeypatch.setattr(sweep, "run_sweep", unreachable)
    assert _cli([path, "--out", tmp_path / "u", "--scheduler", "tcp://127.0.0.1:9",
                 "--quiet"]) == 1
    assert "cannot reach the Dask scheduler" in capsys.readouterr().err


#: ``twinlift sweep`` (:func:`twinlift.cli.main`) in a child that handles SIGINT like a
#: terminal's Ctrl-C (even when started with SIGINT ignored), prints a line on stdout when chunk
#: 2 starts (chunks 0 and 1 are on disk then: in-process chunks run in order) and blocks there
#: until a signal arrives, so that the test never races the sweep, however loaded the machine is
SWEEP_CHILD = """
import signal, sys
signal.signal(signal.SIGINT, signal.default_int_handler)
from twinlift import sweep
real = sweep.run_chunk

def run_chunk(problem, samples, *args, **kwargs):
    if int(samples.index[0]) == 20:
        print("twinlift-test: chunk 2 started", flush=True)
        while True:
            signal.pause()  # SIGINT raises KeyboardInterrupt here, inside the sweep's loop
    return real(problem, samples, *args, **kwargs)

sweep.run_chunk = run_chunk
from twinlift.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_sigint_during_a_sweep_keeps_the_finished_chunks(tmp_path):
    import subprocess
    import sys

    path = tmp_path / "s.toml"
    _scenario(samples=60, chunk_size=10).save(path)
    out = tmp_path / "o"
    with open(tmp_path / "stderr.txt", "w") as stderr:  # a file: it cannot fill and block
        proc = subprocess.Popen([sys.executable, "-c", SWEEP_CHILD, "sweep", str(path), "--out",
                                 str(out), "--quiet", "--no-figures"], stdout=subprocess.PIPE,
                                stderr=stderr, text=True)
    watchdog = threading.Timer(CHILD_WAIT, proc.kill)  # bounds the blocking read below
    watchdog.start()
    try:
        lines = []
        for line in proc.stdout:  # until the marker, or EOF if the child ends
            lines.append(line)
            if line.startswith("twinlift-test: chunk 2 started"):
                break
        else:
            proc.wait(timeout=CHILD_WAIT)
            pytest.fail(f"the sweep ended ({proc.returncode}) before chunk 2: {lines} "
                        f"{(tmp_path / 'stderr.txt').read_text()}")
        watchdog.cancel()
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=CHILD_WAIT)
    finally:
        watchdog.cancel()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    err = (tmp_path / "stderr.txt").read_text()
    assert proc.returncode == EXIT_INTERRUPTED, err
    assert "continue with --resume" in err
    table, attrs = sweep.load_sweep(out)
    assert attrs["status"] == "partial"
    assert list(table.index) == list(range(20))  # chunks 0 and 1, whole
    assert json.loads((out / "sweep.json").read_text())["status"] == "interrupted"
    assert sorted(p.name for p in (out / "chunks").iterdir()) == [
        "chunk-000000.npz", "chunk-000001.npz"]


def test_a_chunk_file_appears_complete_under_its_final_name_only(tmp_path, monkeypatch):
    (tmp_path / "chunks").mkdir()
    seen = {}
    real_replace = os.replace

    def replace(src, dst):  # the moment the final name appears
        seen["tmp"], seen["final"] = Path(src), Path(dst)
        seen["listing_before"] = sorted(p.name for p in (tmp_path / "chunks").iterdir())
        real_replace(src, dst)

    monkeypatch.setattr(tables.os, "replace", replace)
    metrics, imetrics = np.ones((3, 2)), np.zeros((3, 1), np.int64)
    tables.save_chunk(tmp_path, 7, 21, 24, metrics, imetrics)
    # while being written, nothing in the folder matches the finished-chunk pattern
    assert not fnmatch.filter(seen["listing_before"], "chunk-*.npz"), seen["listing_before"]
    assert seen["final"] == tmp_path / "chunks" / "chunk-000007.npz"
    assert tables.finished_chunks(tmp_path) == {7}
    m, im = tables.load_chunk(tmp_path, 7, 21, 24)
    np.testing.assert_array_equal(m, metrics)
    np.testing.assert_array_equal(im, imetrics)


def test_ctrl_c_between_a_chunk_write_and_its_bookkeeping_keeps_the_chunk(tmp_path,
                                                                          monkeypatch):
    real = tables.save_chunk

    def save_then_interrupt(out, c, *args):
        real(out, c, *args)
        if c == 1:  # chunk 1 is on disk, but run_sweep has not recorded it yet
            raise KeyboardInterrupt

    monkeypatch.setattr(tables, "save_chunk", save_then_interrupt)
    outcome = sweep.run_sweep(_scenario(), out=tmp_path / "o", progress=False, figures=False,
                              worst=0)
    assert outcome.status == "interrupted" and outcome.chunks_run == [0, 1]
    assert list(outcome.table.index) == list(range(10))


def test_a_sweep_of_vehicle_knobs_and_noise_replays_its_worst_cases(tmp_path):
    """[sweep.vehicle] and [sweep.sensors]: each worst case carries its own [vehicle] and
    [sensors] (with its noise seed), and ``twinlift run`` replays its metrics bit for bit."""
    sc = tl.Scenario.preset("paper").replace({
        "solver.duration": 0.3, "vehicle.motor_time_constant": 0.02, "vehicle.delay": 0.004,
        "vehicle.control_rate": 100.0, "sensors.position.noise": 1e-3,
        "sensors.rod_rate.noise": 1e-2},
        sweep={"samples": 6, "seed": 2, "chunk_size": 3, "window": 0.1, "tolerance": 0.5,
               "vehicle": {"motor_time_constant": {"distribution": "uniform", "low": -0.02,
                                                   "high": 0.03},
                           "delay": {"distribution": "uniform", "low": -0.004, "high": 0.006}},
               "sensors": {"noise_scale": {"distribution": "uniform", "low": -0.5,
                                           "high": 1.0}}})
    done = sweep.run_sweep(sc, out=tmp_path / "veh", progress=False, figures=False, worst=3)
    assert done.status == "completed"
    assert done.table["sensors.seed"].nunique() == 6
    worst = json.loads((done.out / "sweep.json").read_text())["worst"]
    assert len(worst) == 3
    for entry in worst:
        assert entry["reproducible_with_run"], entry
        row = done.table.loc[entry["sample"]]
        one = tl.load_scenario(done.out / entry["scenario_toml"])
        assert one.vehicle.motor_time_constant == row["vehicle.motor_time_constant"]
        assert one.sensors.seed == row["sensors.seed"]
        out = tmp_path / f"replay-{entry['sample']}"
        assert main(["run", str(done.out / entry["scenario_toml"]), "--out", str(out),
                     "--no-figures", "--quiet"]) == 0
        summary = json.loads((out / "summary.json").read_text())
        for in_table, replayed in _replayed_metrics(row, summary):
            assert in_table == replayed, (entry["sample"], in_table, replayed)
