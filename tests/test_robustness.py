"""The robustness study: one vehicle knob at a time, curves and thresholds
(twinlift/analysis/robustness.py, ``twinlift robustness``)."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

import twinlift as tl
from twinlift.analysis.robustness import hover_thrust, robustness_study
from twinlift.cli import main

pytestmark = pytest.mark.filterwarnings("ignore::twinlift.InitialStateProjectedWarning")


def _step_response() -> tl.Scenario:
    """The paper's system moving its rod 0.2 m to a setpoint in 4 s (Euler, h = 2 ms)."""
    return tl.Scenario.preset("paper").replace({
        "reference": {"position": {"kind": "setpoint", "position": [0.0, 0.0, 0.0]},
                      "attitude": {"kind": "constant", "direction": [0.0, 1.0, 0.0]}},
        "initial": {"x_r": [0.2, 0.0, 0.0], "q_r": [0.0, 1.0, 0.0],
                    "q_1": [0.0, 0.0, -1.0], "q_2": [0.0, 0.0, -1.0]},
        "solver.duration": 4.0})


def _converges(sc: tl.Scenario, changes: dict) -> bool:
    """The study's success flag: the verdict of docs/verdict.md (``success``)."""
    import pandas as pd

    table = tl.simulate_batch(sc, pd.DataFrame({k: [v] for k, v in changes.items()}),
                              tolerance=0.05, window=1.0, progress=False)
    return bool(table["success"].iloc[0])


@pytest.fixture(scope="module")
def study():
    sc = _step_response()
    return sc, robustness_study(sc, ("delay", "thrust_max", "noise"), points=5, seeds=(0, 1),
                                ranges={"delay": (0.0, 0.3), "noise": (0.0, 0.2)})


def test_each_threshold_converges_and_the_next_value_does_not(study):
    sc, result = study
    delay = result["delay"]
    lo, hi = delay.brackets[0]
    assert hi - lo == pytest.approx(sc.solver.dt)  # bisected to one plant step
    assert _converges(sc, {"vehicle.delay": lo}) and not _converges(sc, {"vehicle.delay": hi})
    thrust = result["thrust_max"]
    lo, hi = thrust.brackets[0]  # smaller is harder: lo converges, hi (a lower limit) does not
    assert hi < lo and (lo - hi) <= 0.01 * lo
    assert _converges(sc, {"vehicle.thrust_max": lo})
    assert not _converges(sc, {"vehicle.thrust_max": hi})
    assert thrust.extra["thresholds_over_hover"][0] == lo / hover_thrust(sc)


def test_thresholds_per_seed_and_their_spread(study):
    _, result = study
    noise = result["noise"]
    assert noise.seeds == [0, 1] and len(noise.thresholds) == 2
    assert noise.spread == max(noise.thresholds) - min(noise.thresholds)
    assert noise.threshold == min(noise.thresholds)  # the one that holds for both seeds
    # nothing random without noise: one run per point, spread 0
    assert result["delay"].seeds == [] and result["delay"].spread == 0.0
    # the curve grows with the knob: the hardest grid point tracks worse than the ideal one
    errors = np.asarray(noise.mean_e_x[0])
    assert errors[-1] > errors[0]


def test_the_study_does_not_depend_on_threads(study):
    sc, result = study
    again = robustness_study(sc, ("delay",), points=5, threads=1,
                             ranges={"delay": (0.0, 0.3)})["delay"]
    assert again.brackets == result["delay"].brackets
    assert again.mean_e_x == result["delay"].mean_e_x


def test_bad_input_names_the_field():
    sc = _step_response()
    with pytest.raises(tl.ScenarioError, match="knobs = \\['lag'\\]") as e:
        robustness_study(sc, ("lag",))
    assert e.value.field == "knobs"
    with pytest.raises(tl.ScenarioError, match="solver.integrator = 'rk4'"):
        robustness_study(sc.replace({"solver.integrator": "rk4"}), ("delay",))


def test_cli_writes_the_study_and_refuses_to_overwrite_it(tmp_path, capsys):
    path = tmp_path / "step.toml"
    path.write_text(_step_response().to_toml())
    out = tmp_path / "rob"
    args = ["robustness", str(path), "--knobs", "delay", "--points", "3", "--seeds", "1",
            "--out", str(out)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(args) == 0
    text = capsys.readouterr().out
    assert "delay (max)" in text
    data = json.loads((out / "robustness.json").read_text())
    assert data["knobs"]["delay"]["threshold"] is not None
    assert (out / "robustness.png").stat().st_size > 0 and (out / "robustness.csv").exists()
    assert main(args) == 2
    assert "already holds" in capsys.readouterr().err
    assert main(["robustness", str(path), "--knobs", "lag", "--out", str(tmp_path / "b")]) == 2
    assert "knobs" in capsys.readouterr().err


def test_paper_realistic_tracks_with_its_gains_and_not_with_the_papers():
    """The preset's claim (docs/robustness.md): with the cable gains halved it tracks to
    millimetres (rms |e_x| over the last 10 s measured 2.4 mm); with the paper's gains on the
    same vehicle the rod stays ~0.33 m off."""
    sc = tl.Scenario.preset("paper-realistic")
    assert sc.vehicle.active and sc.sensors.active and sc.estimator.active
    good = tl.simulate(sc, progress=False)
    paper_gains = tl.Scenario.preset("paper-full").gains.model_dump()
    bad = tl.simulate(sc.replace({"gains": paper_gains}), progress=False)
    assert good.ok and bad.ok

    def rms_tail(r):
        return float(np.sqrt(np.mean(r.error_array[r.t >= 10.0, 0] ** 2)))

    assert rms_tail(good) < 5e-3
    assert rms_tail(bad) > 0.1
    assert max(good.summary()["limited_fraction"]["thrust"]) > 0.0  # the limit is reached


def test_a_scenario_on_rk4_runs_as_rk4_zoh_with_a_note(tmp_path, capsys):
    """paper-full's rk4 has no held vehicle inputs: the command runs it as rk4-zoh and says so
    (an explicit --integrator is taken as given)."""
    path = tmp_path / "full.toml"
    path.write_text(tl.Scenario.preset("paper-full").replace({"solver.duration": 0.3}).to_toml())
    out = tmp_path / "rob"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["robustness", str(path), "--knobs", "delay", "--points", "3", "--seeds",
                     "1", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "rk4 -> rk4-zoh" in err
    assert json.loads((out / "robustness.json").read_text())["knobs"]["delay"]["values"]
