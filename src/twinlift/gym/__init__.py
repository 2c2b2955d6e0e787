"""Gymnasium environments of twinlift (``docs/gym.md``); needs the ``gym`` extra.

``import twinlift.gym`` registers the environment id ``twinlift/TwinLift-v0``::

    import gymnasium
    import twinlift.gym  # noqa: F401  (registers the id)

    env = gymnasium.make("twinlift/TwinLift-v0", scenario="paper", action="residual")
    envs = gymnasium.make_vec("twinlift/TwinLift-v0", num_envs=1024)  # one compiled call/step

``gymnasium.make`` builds :class:`TwinLiftEnv` (:mod:`twinlift.gym.env`); ``make_vec`` builds
:class:`TwinLiftVectorEnv` (:mod:`twinlift.gym.vector`). ``import twinlift`` alone does not
import gymnasium.
"""

from __future__ import annotations

import gymnasium

from twinlift.gym.env import (
    ACTION_FIELDS,
    ACTION_MODES,
    DEFAULT_PERTURBATION,
    DEFAULT_WEIGHTS,
    OBSERVATION_FIELDS,
    TwinLiftEnv,
)
from twinlift.gym.vector import TwinLiftVectorEnv

__all__ = ["ENV_ID", "TwinLiftEnv", "TwinLiftVectorEnv", "OBSERVATION_FIELDS", "ACTION_FIELDS",
           "ACTION_MODES", "DEFAULT_WEIGHTS", "DEFAULT_PERTURBATION"]

#: the registered id
ENV_ID = "twinlift/TwinLift-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="twinlift.gym.env:TwinLiftEnv",
                       vector_entry_point="twinlift.gym.vector:TwinLiftVectorEnv")
