"""Characterisation cases: runs whose every array is fingerprinted (SHA-256) in ``digests.json``.

The digests are the safety net of the engine redesign: a refactor that keeps the order of the
floating-point operations keeps every bit, so any change of a digest is either a bug or a
deliberate change of semantics (listed in ``tests/golden/README.md`` with the new digest).

``python tests/golden/cases.py --write`` regenerates ``digests.json``; do it only on purpose.
"""

from __future__ import annotations

import hashlib
import json
import sys
import warnings
from pathlib import Path

import numpy as np

import twinlift as tl

DIGESTS = Path(__file__).with_name("digests.json")

#: the sweep table of the batch cases: plant mass, a cable gain, initial cable angles and offsets
BATCH_SWEEP = {
    "samples": 256, "seed": 3, "method": "lhs",
    "params": {"m_r": {"distribution": "uniform", "low": -0.2, "high": 0.2, "relative": True}},
    "gains": {"k_q1": {"distribution": "normal", "std": 3.0, "low": -8.0}},
    "initial": {"cable_angle": 0.4, "cables": [1, 2], "position_offset": 0.3},
}


def _hover_elastic(**changes):
    centre = (0.0, 0.0, 0.0)
    return tl.Scenario.preset("paper-physical").replace({
        "model": "elastic",
        "initial": {"x_r": centre, "q_r": (0.0, 1.0, 0.0), "q_1": (0.0, 0.0, -1.0),
                    "q_2": (0.0, 0.0, -1.0)},
        "reference.position": {"kind": "setpoint", "position": centre},
        "reference.attitude": {"kind": "constant", "direction": (0.0, 1.0, 0.0)},
        "cable.start": "static", "solver.dt": 1e-3, **changes})


def single_cases() -> dict[str, tuple[tl.Scenario, dict]]:
    """name -> (scenario, keyword overrides of ``tl.simulate``)."""
    paper = tl.Scenario.preset("paper")
    full = tl.Scenario.preset("paper-full")
    random_force = {"kind": "random", "bound": 0.5, "hold": 0.1, "seed": 11}
    return {
        "paper": (paper, {}),
        "paper-physical": (tl.Scenario.preset("paper-physical"), {}),
        "paper-full": (full, {}),
        "paper-rk4-zoh": (paper, {"integrator": "rk4-zoh", "duration": 5.0}),
        "paper-rk4": (paper, {"integrator": "rk4", "duration": 5.0}),
        "paper-nofeedforward": (paper, {"feedforward": "none", "duration": 5.0}),
        "paper-full-euler": (full, {"integrator": "euler", "dt": 2.5e-4, "duration": 2.0}),
        # semantics change on purpose in the redesign (f_j and M_j held, not f_j R_j e3)
        "paper-full-rk4-zoh": (full, {"integrator": "rk4-zoh", "duration": 2.0}),
        "elastic-rk4": (full.replace({"attitude.enabled": False}), {"duration": 5.0}),
        "tension-only-drop": (_hover_elastic(**{
            "reference.position": {"kind": "setpoint", "position": (0.0, 0.0, -5.0)},
            "cable.tension_only": True, "cable.start": "unstretched",
            "solver.integrator": "rk4", "solver.dt": 5e-4, "solver.duration": 2.0}), {}),
        "elastic-radau": (full.replace({"attitude.enabled": False}),
                          {"integrator": "radau", "dt": 1e-3, "duration": 0.5}),
        # semantics change on purpose in the redesign (one counter-based realisation)
        "paper-random-force": (paper.replace({"disturbance.rod_force": random_force}),
                               {"duration": 5.0}),
    }


def batch_cases() -> dict[str, tl.Scenario]:
    """name -> scenario with a ``[sweep]`` table; euler runs the lanes kernel, rk4 the AoS one."""
    # J_r pinned to the paper's value: the m_r sweep then leaves J_r alone, as it did when the
    # digests were first computed (the rule "J_r follows m_r and L_r" came later)
    base = tl.Scenario.preset("paper").replace({"solver.duration": 2.0, "sweep": BATCH_SWEEP,
                                                "params.J_r": (2.0 / 3.0) * 0.5 * 1.0**2})
    return {
        "batch-euler-lanes": base,
        "batch-rk4-aos": base.replace({"solver.integrator": "rk4", "solver.dt": 4e-3}),
    }


def _sha(a) -> str:
    a = np.ascontiguousarray(np.asarray(a, dtype=np.float64))
    return hashlib.sha256(a.tobytes()).hexdigest()[:24]


def result_digest(res) -> dict:
    """Digests of every array of a Result, its status and its events."""
    out = {"status": res.status, "n": int(res.t.size),
           "events": _sha([[e.index, e.time, e.value] for e in res.events] or [[0.0]]),
           "event_kinds": sorted({e.kind for e in res.events})}
    for name in res.SERIES + res.OPTIONAL_SERIES:
        value = getattr(res, name)
        if value is not None:
            out[name] = _sha(value)
    return out


def table_digest(table) -> dict:
    """Digests of every column of a batch metrics table."""
    out = {}
    for c in table.columns:
        column = table[c]
        if column.dtype.kind in "biuf":
            out[str(c)] = _sha(column.to_numpy(dtype=float))
        else:  # status, event kinds: the text of every row
            text = "\n".join(map(str, column.tolist())).encode()
            out[str(c)] = hashlib.sha256(text).hexdigest()[:24]
    return out


def compute() -> dict:
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for name, (sc, overrides) in single_cases().items():
            out[name] = result_digest(tl.simulate(sc, progress=False, **overrides))
        for name, sc in batch_cases().items():
            out[name] = table_digest(tl.simulate_batch(sc, 256, progress=False))
    return out


if __name__ == "__main__":
    digests = compute()
    if "--write" in sys.argv:
        DIGESTS.write_text(json.dumps(digests, indent=1, sort_keys=True) + "\n")
        print(f"wrote {DIGESTS}")
    else:
        print(json.dumps(digests, indent=1, sort_keys=True))
