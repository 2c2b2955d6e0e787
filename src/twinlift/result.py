"""The result of one simulation: named time series, events, status and the scenario.

Arrays are read-only views; shapes use ``n`` for the number of recorded samples (``n_steps + 1``
for a completed run, fewer for a run stopped by a fatal event).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from twinlift.events import Event
from twinlift.layout import ERROR_NAMES, STATE_FIELDS
from twinlift.models.reduced import quadrotor_positions

if TYPE_CHECKING:
    from twinlift.scenario import Scenario


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class Result:
    """A closed-loop run.

    Attributes
    ----------
    scenario : Scenario
        The scenario as run (overrides applied).
    t : (n,) s
    state : (n, 24)
        Reduced state, layout of :mod:`twinlift.layout`; named views in :attr:`states`.
    inputs : (n, 2, 3) N
        Thrust forces ``u_1, u_2`` (inertial frame) computed at each sample.
    tensions : (n, 2) N
        Cable tensions ``T_1, T_2`` from the tension solve with those inputs.
    error_array : (n, 8)
        Error norms in the order of :data:`twinlift.layout.ERROR_NAMES`; named in :attr:`errors`.
    reference_array : (n, 2, 3)
        Desired rod centre ``x_d`` (m) and direction ``q̃_r`` at each sample.
    events : tuple of Event
    status : {"completed", "stopped", "interrupted"}
    plant_state : (n, 24), optional
        Elastic model: the plant's own state (layout ``E_*`` of :mod:`twinlift.layout`);
        ``state`` then holds the measured reduced state (cable directions from positions).
    applied_forces : (n, 2, 3) N, optional
        Attitude layer or ``[vehicle]``: the forces actually applied (``f_j R_j e3``; after the
        vehicle's limits, delay and lag), while ``inputs`` are commanded.
    cables : (n, 2, 2), optional
        Elastic model: cable lengths ``l_j`` (m) and rates ``l̇_j`` (m/s).
    attitudes : (n, 2, 3, 3), optional
        Attitude layer: ``R_j`` (body to inertial).
    body_rates : (n, 2, 3) rad/s, optional
    attitude_errors : (n, 2, 2), optional
        ``|e_Rj|`` (-) and ``|e_Ωj|`` (rad/s).
    limits : (n, 2), optional
        ``[vehicle]``: bit flags of the limits active in the command applied at each sample
        (1 thrust magnitude, 2 tilt, 4 moment, 8 rotor speed); fractions in :meth:`summary`.
    rotor_speeds : (n, 2, 4) rad/s, optional
        ``[vehicle.rotors]``: the rotor speeds that give the applied thrust and moments.
    applied_moments : (n, 2, 3) N m, optional
        Attitude layer: the body moments ``M_j`` actually applied (body frame; with a vehicle
        after its limits, delay and lag), held over the step that follows the sample.
    """

    scenario: Scenario
    t: np.ndarray
    state: np.ndarray
    inputs: np.ndarray
    tensions: np.ndarray
    error_array: np.ndarray
    reference_array: np.ndarray
    events: tuple[Event, ...] = ()
    status: str = "completed"
    events_dropped: int = 0
    plant_state: np.ndarray | None = None
    applied_forces: np.ndarray | None = None
    cables: np.ndarray | None = None
    attitudes: np.ndarray | None = None
    body_rates: np.ndarray | None = None
    attitude_errors: np.ndarray | None = None
    limits: np.ndarray | None = None
    rotor_speeds: np.ndarray | None = None
    applied_moments: np.ndarray | None = None
    _cache: dict = field(default_factory=dict, repr=False)

    #: series present for every run, and those only some models record
    SERIES = ("t", "state", "inputs", "tensions", "error_array", "reference_array")
    OPTIONAL_SERIES = ("plant_state", "applied_forces", "cables", "attitudes", "body_rates",
                       "attitude_errors", "limits", "rotor_speeds", "applied_moments")
    #: bit flags of :attr:`limits` ("rotor" only with ``[vehicle.rotors]``)
    LIMIT_FLAGS = {"thrust": 1, "tilt": 2, "moment": 4, "rotor": 8}

    def __post_init__(self):
        for name in self.SERIES:
            object.__setattr__(self, name, _frozen(np.asarray(getattr(self, name), dtype=float)))
        for name in self.OPTIONAL_SERIES:
            if getattr(self, name) is not None:
                object.__setattr__(self, name,
                                   _frozen(np.asarray(getattr(self, name), dtype=float)))

    # ------------------------------------------------------------------ named views
    @property
    def states(self) -> dict[str, np.ndarray]:
        """``{"x_r": (n,3), "v_r", "q_r", "omega_r", "q_1", "omega_1", "q_2", "omega_2"}``."""
        return {name: self.state[:, i:i + 3] for name, i in STATE_FIELDS.items()}

    @property
    def errors(self) -> dict[str, np.ndarray]:
        """``{"e_x": (n,), ..., "e_w2": (n,)}``: norms of the error vectors (``docs/equations.md``
        §4)."""
        return {name: self.error_array[:, i] for i, name in enumerate(ERROR_NAMES)}

    @property
    def reference(self) -> dict[str, np.ndarray]:
        """``{"x_d": (n,3), "q_r_d": (n,3)}``."""
        return {"x_d": self.reference_array[:, 0], "q_r_d": self.reference_array[:, 1]}

    @property
    def quad_positions(self) -> np.ndarray:
        """Quadrotor positions ``x_Qj = p_j − L_c q_j``: (n, 2, 3) m."""
        if "quad" not in self._cache:
            if self.plant_state is not None:
                from twinlift.layout import E_X_Q1, E_X_Q2

                quad = np.stack([self.plant_state[:, E_X_Q1:E_X_Q1 + 3],
                                 self.plant_state[:, E_X_Q2:E_X_Q2 + 3]], axis=1)
            else:
                quad = quadrotor_positions(self.state, self.scenario.params.to_array())
            self._cache["quad"] = _frozen(quad)
        return self._cache["quad"]

    @property
    def thrust_norms(self) -> np.ndarray:
        """``|u_1|, |u_2|``: (n, 2) N."""
        return np.linalg.norm(self.inputs, axis=2)

    @property
    def ok(self) -> bool:
        """True when the run reached its final time without a fatal event."""
        return self.status == "completed"

    def failure_message(self) -> str:
        fatal = [e for e in self.events if e.fatal]
        return fatal[-1].message if fatal else ""

    # ------------------------------------------------------------------ metrics
    def settling_time(self, fraction: float = 0.02) -> float | None:
        """First time after which ``|z(t)| ≤ fraction · max_t |z(t)|`` holds for good (s).

        ``z`` is the 8-vector of error norms. ``None`` if the run never settles.
        """
        from twinlift.metrics import settling_time  # one definition, shared with the batch kernel

        return settling_time(self.error_array, self.t, fraction)

    def verdict(self, criteria=None):
        """The success verdict of the run (:class:`twinlift.verdict.Verdict`): success, or each
        failed criterion with its time; ``criteria`` (``SuccessCriteria``) defaults to the
        scenario's ``[success]`` (``docs/verdict.md``)."""
        from twinlift.verdict import result_verdict

        return result_verdict(self, criteria)

    def summary(self) -> dict:
        """Final and peak error norms, applied and commanded peak thrusts, peak applied moments,
        largest tilts, minimum tensions, settling time, events and the success verdict."""
        from twinlift.verdict import result_verdict, series_quantities, tilt_degrees

        empty = self.t.size == 0
        q = series_quantities(self)
        optional = lambda v: [None, None] if empty or not np.all(np.isfinite(v)) else \
            [float(x) for x in v]  # noqa: E731
        return {
            "scenario": self.scenario.name,
            "model": self.scenario.model,
            "attitude_layer": self.scenario.attitude.enabled,
            "status": self.status,
            "integrator": self.scenario.solver.integrator,
            "dt": self.scenario.solver.dt,
            "t_final": None if empty else float(self.t[-1]),
            "n_samples": int(self.t.size),
            "final": {k: (None if empty else float(v[-1])) for k, v in self.errors.items()},
            "max": {k: (None if empty else float(v.max())) for k, v in self.errors.items()},
            "u_peak": optional(q["applied_peak"]),
            "u_peak_commanded": [None, None] if empty else
            [float(v) for v in self.thrust_norms.max(axis=0)],
            "moment_peak": optional(q["moment_peak"]),
            "tilt_max": optional(tilt_degrees(q["tilt_cos_min"])),
            "tension_min": [None, None] if empty else [float(v) for v in self.tensions.min(axis=0)],
            "settling_time": self.settling_time(),
            "events": [e.as_dict() for e in self.events],
            "events_dropped": self.events_dropped,
            **({} if self.limits is None else {"limited_fraction": self.limited_fraction()}),
            "verdict": result_verdict(self, quantities=q).as_dict(),
        }

    def limited_fraction(self) -> dict[str, list[float]]:
        """``[vehicle]``: per limit (thrust, tilt, moment) the fraction of the samples at which
        it was active in the applied command, per quadrotor (empty without a vehicle)."""
        if self.limits is None or self.t.size == 0:
            return {}
        flags = self.limits.astype(np.int64)
        rotors = self.scenario.vehicle.rotors is not None
        return {name: [float(v) for v in ((flags & bit) != 0).mean(axis=0)]
                for name, bit in self.LIMIT_FLAGS.items() if name != "rotor" or rotors}

    # ------------------------------------------------------------------ persistence
    def save(self, path: str | Path) -> Path:
        """Write the run to HDF5 (layout in ``docs/archive.md``); see :func:`load_result`."""
        from twinlift.io import save_result  # h5py only when a run is saved

        return save_result(self, path)

    def __repr__(self) -> str:
        return (f"Result(scenario={self.scenario.name!r}, status={self.status!r}, "
                f"samples={self.t.size}, events={len(self.events)})")


def load_result(path: str | Path) -> Result:
    """Read an archive written by :meth:`Result.save` back into a :class:`Result`."""
    from twinlift.io import read_archive

    return Result(**read_archive(path))
