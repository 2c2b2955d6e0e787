"""Characterisation digests: every array of the runs of ``tests/golden/cases.py``, bit for bit.

A refactor that keeps the order of the floating-point operations keeps every digest; a changed
digest is a bug or a deliberate change of semantics (then regenerate on purpose and say why in
``tests/golden/README.md``).
"""

from __future__ import annotations

import importlib.util
import json
import warnings
from pathlib import Path

import numpy as np
import pytest

import twinlift as tl

_GOLDEN = Path(__file__).with_name("golden")
_spec = importlib.util.spec_from_file_location("golden_cases", _GOLDEN / "cases.py")
cases = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cases)

STORED = json.loads((_GOLDEN / "digests.json").read_text())
SINGLE = cases.single_cases()
BATCH = cases.batch_cases()


def test_every_case_has_a_stored_digest():
    assert set(STORED) == set(SINGLE) | set(BATCH)


def _differences(stored: dict, now: dict) -> list[str]:
    keys = sorted(set(stored) | set(now))
    return [f"{k}: stored {stored.get(k)!r}, now {now.get(k)!r}" for k in keys
            if stored.get(k) != now.get(k)]


@pytest.mark.parametrize("name", sorted(SINGLE))
def test_single_run_digests(name):
    sc, overrides = SINGLE[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        res = tl.simulate(sc, progress=False, **overrides)
    diff = _differences(STORED[name], cases.result_digest(res))
    assert not diff, f"{name} changed:\n" + "\n".join(diff)


@pytest.mark.parametrize("name", sorted(BATCH))
def test_batch_table_digests(name):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        table = tl.simulate_batch(BATCH[name], 256, progress=False)
    diff = _differences(STORED[name], cases.table_digest(table))
    assert not diff, f"{name} changed:\n" + "\n".join(diff)


def test_the_digest_sees_one_ulp_and_nothing_else():
    """Rerunning gives the same digest; one ulp in the initial rod position changes it."""
    sc, _ = SINGLE["paper"]
    x_r = list(sc.initial.x_r)
    x_r[0] = float(np.nextafter(x_r[0], np.inf))
    moved = sc.replace({"initial.x_r": tuple(x_r)})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tl.InitialStateProjectedWarning)
        first, again, shifted = (cases.result_digest(tl.simulate(s, duration=1.0, progress=False))
                                 for s in (sc, sc, moved))
    assert first == again
    assert first["state"] != shifted["state"]
