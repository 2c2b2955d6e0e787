"""Conformance vectors (tests/data/): every intermediate of the controller and the plants.

Each case's inputs are fed as written; every output field is compared as a whole with
``norm(mine − expected) <= rtol·norm(expected) + atol`` at the tolerances the file states.
"""

from __future__ import annotations

import hashlib
import json
import os

import numpy as np
import pytest

from _vectors import DEFAULT_PATH, ENV_VAR, SHA256, vectors_path
from twinlift.control.geometric import control_terms_dict
from twinlift.layout import GAIN_FIELDS, PARAM_FIELDS, STATE_FIELDS, STATE_SIZE
from twinlift.models.reduced import reduced_outputs_dict

VECTORS_PATH = vectors_path()
VECTORS = json.loads(VECTORS_PATH.read_text())
CASES = VECTORS["cases"]
TOL = VECTORS["tolerances"]
DERIVATIVE_FIELDS = set(TOL["derivative_chain_fields"])


def _rtol(section: str, field: str) -> float:
    if f"{section}.{field}" in DERIVATIVE_FIELDS or f"{section}.*" in DERIVATIVE_FIELDS:
        return TOL["rtol_derivative_chain"]
    return TOL["rtol_algebraic"]


def _check(mine, expected, rtol: float, label: str) -> float:
    mine = np.asarray(mine, dtype=float)
    expected = np.asarray(expected, dtype=float)
    assert mine.shape == expected.shape, f"{label}: shape {mine.shape} != {expected.shape}"
    err = float(np.linalg.norm(mine - expected))
    bound = rtol * float(np.linalg.norm(expected)) + TOL["atol"]
    assert err <= bound, f"{label}: |mine - expected| = {err:.3e} > {bound:.3e}"
    return err


def _inputs(case):
    inputs = case["inputs"]
    x = np.empty(STATE_SIZE)
    for name, start in STATE_FIELDS.items():
        x[start:start + 3] = inputs["state"][name]
    params = np.empty(len(PARAM_FIELDS))
    for name, index in PARAM_FIELDS.items():
        params[index] = inputs["parameters"][name]
    gains = np.empty(len(GAIN_FIELDS))
    for name, index in GAIN_FIELDS.items():
        gains[index] = inputs["gains"][name]
    desired = inputs["desired"]
    xd = np.array([desired["x_d"][f"d{k}"] for k in range(5)])
    qd = np.array([desired["q_r_d"][f"d{k}"] for k in range(5)])
    return x, xd, qd, params, gains


@pytest.mark.skipif(bool(os.environ.get(ENV_VAR)), reason=f"{ENV_VAR} points to another file")
def test_data_file_is_unchanged():
    """The repository copy is byte for byte the file as received (an accidental edit fails here)."""
    assert VECTORS_PATH == DEFAULT_PATH
    digest = hashlib.sha256(DEFAULT_PATH.read_bytes()).hexdigest()
    assert digest == SHA256, f"{DEFAULT_PATH}: SHA-256 {digest}, expected {SHA256}"


def test_file_has_eight_cases():
    assert len(CASES) == 8
    assert {c["id"] for c in CASES} == set(range(1, 9))


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c['id']}-{c['name']}")
def test_controller(case):
    x, xd, qd, params, gains = _inputs(case)
    mine = control_terms_dict(x, xd, qd, params, gains)
    compared = 0
    for stage, fields in case["controller"].items():
        for field, expected in fields.items():
            key = f"{stage}.{field}"
            assert key in mine, f"controller output {key} is not computed"
            _check(mine[key], expected, _rtol(f"controller.{stage}", field), key)
            compared += 1
    assert compared == 62  # D0 4 + L0 14 + L1 14 + L2 8 + C 2x11: every documented field


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c['id']}-{c['name']}")
def test_reduced_plant(case):
    x, _, _, params, _ = _inputs(case)
    plant = case["reduced_plant"]
    mine = reduced_outputs_dict(x, plant["inputs"]["u_1"], plant["inputs"]["u_2"], params)
    for field, expected in plant["outputs"].items():
        _check(mine[field], expected, TOL["rtol_algebraic"], f"reduced_plant.{field}")


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c['id']}-{c['name']}")
def test_derived(case):
    from twinlift.params import PhysicalParams

    p = case["inputs"]["parameters"]
    # J_Q is left out: the random cases' J_Q need not be a physical rigid-body inertia (the
    # scenario validator demands the triangle inequality), and it plays no part here
    params = PhysicalParams(m_Q=p["m_Q"], m_r=p["m_r"], L_r=p["L_r"], L_c=p["L_c"], J_r=p["J_r"],
                            g=p["g"])
    derived = case["derived"]
    _check(params.j_r, derived["j_r"], TOL["rtol_algebraic"], "derived.j_r")
    _check(2 * params.m_Q + params.m_r, derived["m_eff"], TOL["rtol_algebraic"], "derived.m_eff")
    _check(2 * params.m_Q * params.L_r + params.j_r, derived["I_eff"], TOL["rtol_algebraic"],
           "derived.I_eff")


@pytest.mark.parametrize("case", CASES[2:], ids=lambda c: f"{c['id']}-{c['name']}")
def test_reference_generators(case):
    """Our trajectory code, built from each case's generator, reproduces d0..d4 (~1e-14 rel.)."""
    from twinlift.reference import RotatingAttitude, SinesPosition

    desired = case["inputs"]["desired"]
    gen = desired["x_d_generator"]
    assert gen["type"] == "sum_of_sines"
    position = SinesPosition(amplitude=gen["amplitude"], angular_frequency=gen["frequency"],
                             phase=gen["phase"], offset=gen["offset"])
    rot = desired["q_r_d_generator"]
    assert rot["type"] == "rotation_about_fixed_axis"
    attitude = RotatingAttitude(axis=rot["axis"], initial=rot["q0"], angle=rot["theta0"],
                                rate=rot["theta1"], wobble_amplitude=rot["theta2"],
                                wobble_frequency=rot["nu"], wobble_phase=rot["phi"])
    t = np.array([case["inputs"]["t"]])
    xd = position.evaluate(t, 4)[0]
    qd = attitude.evaluate(t, 4)[0]
    for k in range(5):
        _check(xd[k], desired["x_d"][f"d{k}"], 1e-13, f"x_d d{k}")
        _check(qd[k], desired["q_r_d"][f"d{k}"], 1e-13, f"q_r_d d{k}")


def test_paper_reference_matches_case_1():
    """The paper preset's Lissajous curve gives case 1's desired values at its time."""
    from twinlift.scenario import Scenario

    case = CASES[0]
    sc = Scenario.preset("paper")
    t = np.array([case["inputs"]["t"]])
    xd = sc.reference.position.evaluate(t, 4)[0]
    qd = sc.reference.attitude.evaluate(t, 4)[0]
    for k in range(5):
        _check(xd[k], case["inputs"]["desired"]["x_d"][f"d{k}"], 1e-13, f"x_d d{k}")
        _check(qd[k], case["inputs"]["desired"]["q_r_d"][f"d{k}"], 1e-13, f"q_r_d d{k}")
