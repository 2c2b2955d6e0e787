"""twinlift sweep: engines agree, chunks are exactly-once, resume and Ctrl-C keep the work.

The Dask tests run a LocalCluster of 2 worker processes on the loopback interface only.
"""

from __future__ import annotations

import json
import os
import signal
import threading
import time
import warnings

import numpy as np
import pandas as pd
import pytest

import twinlift as tl
from twinlift import batch, sweep
from twinlift.layout import ERROR_NAMES


@pytest.fixture(autouse=True)
def _quiet_projection():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        yield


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
    assert set(summary["final_error_quantiles"]) == set(ERROR_NAMES)
    assert len(summary["worst"]) == 5
    for name in ("convergence_vs_cable_angle.png", "convergence_vs_parameter.png",
                 "settling_times.png"):
        assert (out / name).stat().st_size > 0
    # the table equals simulate_batch on the stored samples, and the samples equal a fresh draw
    samples = sweep._read_samples(out / "samples.h5")
    pd.testing.assert_frame_equal(
        samples, tl.sampling.draw_samples(_scenario().sweep, scenario=_scenario()),
        check_exact=True)
    direct = batch.simulate_batch(_scenario(), samples)
    pd.testing.assert_frame_equal(direct, table, check_exact=True)


def test_worst_cases_rerun_alone(in_process):
    worst = json.loads((in_process.out / "sweep.json").read_text())["worst"]
    order = sweep._worst_order(in_process.table)
    assert [w["sample"] for w in worst] == [int(in_process.table.index[p]) for p in order[:5]]
    entry = worst[0]
    one = tl.load_scenario(in_process.out / entry["scenario_toml"])
    assert not entry["reproducible_with_run"]  # m_r perturbs the plant only (mismatch)
    # with the controller told the same m_r the run is reproduced exactly
    fixed = in_process.table.loc[[entry["sample"]]].copy()
    fixed["controller.params.m_r"] = fixed["params.m_r"]
    row = batch.simulate_batch(_scenario(), fixed[[c for c in fixed if c.startswith(
        ("params.", "controller.", "gains.", "initial."))]]).iloc[0]
    res = tl.simulate(one)
    assert [row[f"final.{e}"] for e in ERROR_NAMES] == [res.errors[e][-1] for e in ERROR_NAMES]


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


def test_a_worker_killed_mid_run_still_gives_every_sample_once(cluster, tmp_path):
    sc = _scenario(duration=1.0, samples=120, chunk_size=6)
    expected = batch.simulate_batch(sc, tl.sampling.draw_samples(sc.sweep, scenario=sc))
    out = tmp_path / "killed"
    result = {}

    def run():
        result["outcome"] = sweep.run_sweep(sc, out=out, client=cluster, progress=False,
                                            figures=False, worst=0)

    thread = threading.Thread(target=run)
    thread.start()
    killed = None
    deadline = time.monotonic() + 60
    while killed is None and thread.is_alive() and time.monotonic() < deadline:
        busy = [w for w, keys in cluster.processing().items()
                if any(str(k).startswith("twinlift-chunk") for k in keys)]
        if busy and len(list((out / "chunks").glob("chunk-*.npz"))) >= 1:
            pid = cluster.run(os.getpid, workers=[busy[0]])[busy[0]]
            os.kill(pid, signal.SIGKILL)  # the nanny restarts it; its chunks are rescheduled
            killed = pid
        time.sleep(0.01)
    thread.join(120)
    assert killed is not None, "the sweep finished before a worker could be killed"
    outcome = result["outcome"]
    assert outcome.status == "completed"
    table = outcome.table
    assert list(table.index) == list(range(120))  # every sample, once, in order
    assert sorted(outcome.chunks_run) == list(range(20))
    pd.testing.assert_frame_equal(table[expected.columns], expected, check_exact=True)
    cluster.wait_for_workers(2, timeout=60)


# ---------------------------------------------------------------------------------------------
# command line
# ---------------------------------------------------------------------------------------------


def _cli(argv):
    return sweep.main(["sweep", *map(str, argv)])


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


def test_sigint_during_a_sweep_keeps_the_finished_chunks(tmp_path):
    import subprocess
    import sys

    path = tmp_path / "s.toml"
    _scenario(duration=5.0, samples=400, chunk_size=10).save(path)
    out = tmp_path / "o"
    proc = subprocess.Popen([sys.executable, "-m", "twinlift.sweep", "sweep", str(path), "--out",
                             str(out), "--quiet", "--no-figures"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if len(list((out / "chunks").glob("chunk-*.npz"))) >= 2:
            break
        time.sleep(0.02)
    assert proc.poll() is None, "the sweep ended before it could be interrupted"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == sweep.EXIT_INTERRUPTED, err
    assert "continue with --resume" in err
    table, attrs = sweep.load_sweep(out)
    assert attrs["status"] == "partial" and 20 <= len(table) < 400
    assert list(table.index) == list(range(len(table)))  # whole chunks, from the start
    assert json.loads((out / "sweep.json").read_text())["status"] == "interrupted"
