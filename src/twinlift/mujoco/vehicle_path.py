"""The native vehicle path on MuJoCo's plant: ``[vehicle]``, ``[sensors]`` and ``[estimator]``.

With any of the three, :func:`twinlift.mujoco.simulate_mujoco` does not fly
:class:`twinlift.Controller` (which has no vehicle): at each sample it calls the native full
plant's own ``evaluate`` (``twinlift.engine.plants.full_evaluate``, bound to the scenario's
control law) on the state MuJoCo gives, with a workspace of its own kept across the samples.
That is the very code the native loop runs — the controller at its rate, the measurement and
the filter, the limits, the delay ring, the motor lag and the rotor allocation — so the inputs
MuJoCo receives (``applied`` thrusts and moments, held over the ``mj_step``) are what a native
run of the same states would apply, and the series are recorded by the native recorder.
The tensions the guards and the recorder see are MuJoCo's (its tendons), not the native
plant's.
"""

from __future__ import annotations

import numpy as np

from twinlift.engine.controllers import plant_for
from twinlift.engine.plants import delay_ring, make_workspace
from twinlift.engine.record import record_series
from twinlift.engine.structs import Sample
from twinlift.layout import FULL_SIZE


class NativeCommands:
    """The native evaluate and recorder of one run on MuJoCo's states (see the module)."""

    def __init__(self, prep):
        self.model, self.opts = prep.model, prep.options
        self.evaluate_plant = plant_for(prep.model, prep.controller, full=True).evaluate
        self.ws = make_workspace(FULL_SIZE, np.zeros((0, FULL_SIZE)), delay_ring(prep.model))
        self.xd, self.qd, self.stride = prep.xd, prep.qd, prep.ref_stride
        # MuJoCo applies the disturbances itself; the native slope this also forms is unused
        self.no_disturbance = np.zeros((4, 3))

    def evaluate(self, k: int, X: np.ndarray):
        """The native ``Sample`` of sample ``k`` at state ``X`` (48,): the controller (at its
        rate), sensors, estimator and vehicle advanced by one sample; the applied inputs are
        in :attr:`forces` and :attr:`moments`, the error norms in :attr:`errors`."""
        row = k * self.stride
        return self.evaluate_plant(self.model, self.opts, X, self.xd[row], self.qd[row],
                                   self.no_disturbance, self.ws)

    @property
    def forces(self) -> np.ndarray:
        """(2, 3) N: the thrust forces applied over this step (``f_j R_j e3`` with the attitude
        layer)."""
        return self.ws.forces

    @property
    def moments(self) -> np.ndarray:
        """(2, 3) N m: the body moments applied over this step (attitude layer)."""
        return self.ws.moments

    @property
    def errors(self) -> np.ndarray:
        """(8,): the error norms of the sample's true state."""
        return self.ws.err

    def record(self, out: tuple, k: int, X: np.ndarray, sample, T: np.ndarray) -> None:
        """Sample ``k`` into the series ``out`` by the native recorder, with MuJoCo's
        tensions ``T`` (2,)."""
        seen = Sample(sample.n_1, sample.n_2, sample.u_1, sample.u_2, float(T[0]), float(T[1]),
                      sample.problem, sample.index, sample.value)
        record_series(out, k, self.model, X, seen, self.ws)
