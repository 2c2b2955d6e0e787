"""Batches of every model: each sample of ``simulate_batch`` equals ``simulate`` of that sample
alone, bit for bit, for the reduced, elastic, tension-only, attitude-layer and paper-full
closed loops; the table does not depend on the number of threads or on a 2-worker Dask cluster.

Every batch row runs the one loop of ``twinlift.engine.loop`` with the metrics recorder, from
the row's own inputs; ``simulate`` runs the same loop with the series recorder. The samples
vary the plant and controller parameters (``m_Q`` too, so the elastic cable's stiffness and
critical damping change per row), two gains and both initial cable directions.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd
import pytest

import twinlift as tl
from twinlift import batch, sweep
from twinlift.layout import ERROR_NAMES

N_SAMPLES = 64

SWEEP = {
    "samples": N_SAMPLES, "seed": 21, "method": "lhs", "chunk_size": 16, "window": 0.05,
    "tolerance": 0.5,
    "params": {"m_r": {"distribution": "uniform", "low": -0.3, "high": 0.3, "relative": True},
               "m_Q": {"distribution": "uniform", "low": -0.2, "high": 0.2, "relative": True}},
    "gains": {"k_x": {"distribution": "normal", "std": 1.0, "low": -3.0},
              "k_q1": {"distribution": "uniform", "low": -5.0, "high": 5.0}},
    "initial": {"cable_angle": 0.5, "cables": [1, 2]},
}


def _models() -> dict[str, tl.Scenario]:
    paper = tl.Scenario.preset("paper").replace({"solver.duration": 0.3})
    full = tl.Scenario.preset("paper-full").replace({"solver.duration": 0.25})
    elastic = full.replace({"attitude.enabled": False})
    return {
        "reduced": paper.replace({"solver.integrator": "rk4-zoh"}),
        "elastic": elastic,
        # unstretched start and a short drop: the cables go slack and taut again
        "tension-only": elastic.replace({"cable.tension_only": True,
                                         "cable.start": "unstretched"}),
        "attitude": paper.replace({"attitude.enabled": True, "solver.integrator": "rk4",
                                   "solver.dt": 1e-3}),
        "paper-full": full,
    }


MODELS = _models()


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        warnings.simplefilter("ignore", tl.StepSizeWarning)
        yield


@pytest.fixture(scope="module")
def tables() -> dict[str, pd.DataFrame]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        warnings.simplefilter("ignore", tl.StepSizeWarning)
        return {name: batch.simulate_batch(sc.replace(sweep=SWEEP), progress=False)
                for name, sc in MODELS.items()}


def _onset_kind(sc: tl.Scenario) -> str:
    tension_only = sc.model == "elastic" and sc.cable.tension_only
    return "cable_slack" if tension_only else "tension_negative"


def _assert_row_is_the_run(row: pd.Series, result: tl.Result, onset_kind: str) -> None:
    s = result.summary()
    assert row["status"] == s["status"]
    assert row["n_samples"] == s["n_samples"]
    for e in ERROR_NAMES:
        assert row[f"final.{e}"] == s["final"][e], e
        assert row[f"max.{e}"] == s["max"][e], e
        assert row[f"mean.{e}"] == np.cumsum(result.errors[e])[-1] / result.t.size, e
    assert [row["u_peak.u1"], row["u_peak.u2"]] == s["u_peak"]
    assert [row["tension_min.T1"], row["tension_min.T2"]] == s["tension_min"]
    settling = s["settling_time"]
    assert (math.isnan(row["settling_time"]) if settling is None
            else row["settling_time"] == settling)
    assert row["n_tension_negative"] == sum(e.kind == onset_kind for e in result.events)
    assert row["n_events"] == len(result.events)
    fatal = [e for e in result.events if e.fatal]
    assert row["fatal_event"] == (fatal[0].kind if fatal else "")


@pytest.mark.parametrize("name", sorted(MODELS))
def test_every_sample_equals_simulate_alone(name, tables):
    sc = MODELS[name].replace(sweep=SWEEP)
    table = tables[name]
    assert len(table) == N_SAMPLES
    assert table["params.m_Q"].nunique() == N_SAMPLES  # the cable k, c differ per row
    for row in range(N_SAMPLES):
        one, notes = batch.sample_scenario(sc, table, row)
        assert notes == []
        _assert_row_is_the_run(table.iloc[row], tl.simulate(one, progress=False),
                               _onset_kind(sc))


def test_the_models_really_differ(tables):
    """Guard against a batch that silently ran the reduced loop for every model."""
    finals = {name: t["final.e_x"].to_numpy() for name, t in tables.items()}
    names = sorted(finals)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            assert not np.array_equal(finals[a], finals[b]), (a, b)
    assert (tables["tension-only"]["n_tension_negative"] > 0).any()  # cables went slack


@pytest.mark.parametrize("name", sorted(MODELS))
def test_the_table_does_not_depend_on_the_thread_count(name, tables):
    sc = MODELS[name].replace(sweep=SWEEP)
    one_thread = batch.simulate_batch(sc, threads=1, progress=False)
    pd.testing.assert_frame_equal(one_thread, tables[name], check_exact=True)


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


@pytest.mark.parametrize("name", sorted(MODELS))
def test_a_two_worker_cluster_gives_the_same_table(name, tables, cluster, tmp_path):
    sc = MODELS[name].replace(sweep=SWEEP)
    on_dask = sweep.run_sweep(sc, out=tmp_path / name, client=cluster, progress=False,
                              figures=False)
    columns = list(tables[name].columns)
    pd.testing.assert_frame_equal(on_dask.table[columns], tables[name], check_exact=True)
