"""MuJoCo as an external engine for twinlift's controller (``docs/mujoco.md``).

Needs the optional extra ``pip install 'twinlift[mujoco]'``; the ``mujoco`` module itself is
imported only when a model is built, so this package imports without it.

* :func:`model_xml` — the MJCF of a scenario's system (``model = "elastic"``);
* :class:`StateMap` — twinlift's full state (48,) <-> MuJoCo's ``qpos``, ``qvel``;
* :class:`MujocoSystem` — a scenario's MuJoCo model and data, inputs, tensions, one step;
* :func:`simulate_mujoco` — the closed loop, also ``tl.simulate(sc, engine="mujoco")``.
"""

from __future__ import annotations

import importlib

_LAZY = {
    "model_xml": "twinlift.mujoco.model",
    "StateMap": "twinlift.mujoco.model",
    "MujocoMissingError": "twinlift.mujoco.model",
    "require_mujoco": "twinlift.mujoco.model",
    "ROD_AXIAL_FRACTION": "twinlift.mujoco.model",
    "MujocoSystem": "twinlift.mujoco.engine",
    "simulate_mujoco": "twinlift.mujoco.engine",
    "INTEGRATORS": "twinlift.mujoco.engine",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'twinlift.mujoco' has no attribute {name!r}")


def __dir__():
    return __all__
