"""HDF5 run archive: every time series with its unit, the scenario as TOML, events, versions.

Layout (readable with plain ``h5py``; see ``docs/archive.md``)::

    /                attrs: format ("twinlift-run"), format_version, twinlift_version,
                     numpy_version, numba_version, status, partial, integrator, dt,
                     scenario_toml, created
    /t               (n,)      s
    /state/<name>    (n, 3)    x_r m, v_r m/s, q_r 1, omega_r rad/s, q_1, omega_1, q_2, omega_2
    /inputs          (n, 2, 3) N      thrust forces u_1, u_2 (inertial frame)
    /tensions        (n, 2)    N
    /errors/<name>   (n,)      e_x m, e_v m/s, e_qr 1, e_wr rad/s, e_q1 1, e_w1 rad/s, ...
    /reference/x_d   (n, 3)    m;  /reference/q_r_d (n, 3) 1
    /quad_positions  (n, 2, 3) m
    /events          compound table: kind, time (s), step, index, value, fatal, message

Only for some models (absent otherwise):

    /plant_state     (n, 24)      elastic model: the plant state (layout E_* of twinlift.layout)
    /applied_forces  (n, 2, 3) N  attitude layer or vehicle: the forces actually applied
    /cables          (n, 2, 2)    elastic model: cable length l_j (m) and rate l_dot_j (m/s)
    /attitudes       (n, 2, 3, 3) attitude layer: R_j (body to inertial)
    /body_rates      (n, 2, 3)    rad/s, Omega_j in the body frame
    /attitude_errors (n, 2, 2)    |e_Rj| (1) and |e_Omegaj| (rad/s)
    /limits          (n, 2)       vehicle: bit flags of the active limits (1 thrust, 2 tilt,
                                  4 moment, 8 rotor speed)
    /rotor_speeds    (n, 2, 4)    rad/s, vehicle.rotors: speeds of the applied thrust and moments
    /applied_moments (n, 2, 3) N m  attitude layer: the body moments M_j applied
"""

from __future__ import annotations

import datetime as _dt
from pathlib import Path

import h5py
import numpy as np

from twinlift.events import Event
from twinlift.layout import ERROR_NAMES, STATE_FIELDS

FORMAT = "twinlift-run"
#: 2: random disturbance channels are the counter-based realisation of ``disturbance.seed``
#: (version 1 drew them from NumPy generator streams); the layout is unchanged, so both load
FORMAT_VERSION = 2

STATE_UNITS = {"x_r": "m", "v_r": "m/s", "q_r": "1", "omega_r": "rad/s", "q_1": "1",
               "omega_1": "rad/s", "q_2": "1", "omega_2": "rad/s"}
#: optional series: unit and description
OPTIONAL_SERIES = {
    "plant_state": ("mixed", "elastic plant state, layout E_* (x_Q1 v_Q1 x_Q2 v_Q2 x_r v_r q_r "
                             "omega_r)"),
    "applied_forces": ("N", "forces applied (attitude layer: f_j R_j e3; vehicle: after its "
                            "limits, delay and lag), inertial frame"),
    "cables": ("m, m/s", "cable length l_j and rate l_dot_j, last axis (l, l_dot)"),
    "attitudes": ("1", "quadrotor attitudes R_j, body to inertial"),
    "body_rates": ("rad/s", "quadrotor angular velocities Omega_j, body frame"),
    "attitude_errors": ("1, rad/s", "|e_Rj| and |e_Omegaj|, last axis (e_R, e_Omega)"),
    "limits": ("1", "vehicle: bit flags of the active limits (1 thrust, 2 tilt, 4 moment, "
                    "8 rotor speed)"),
    "rotor_speeds": ("rad/s", "vehicle.rotors: the rotor speeds of the applied thrust and "
                              "moments, rotors in the order of docs/vehicle.md"),
    "applied_moments": ("N m", "attitude layer: body moments M_j applied (vehicle: after its "
                               "limits, delay and lag), body frame"),
}
ERROR_UNITS = {"e_x": "m", "e_v": "m/s", "e_qr": "1", "e_wr": "rad/s", "e_q1": "1",
               "e_w1": "rad/s", "e_q2": "1", "e_w2": "rad/s"}


def _dataset(group, name, data, unit, description):
    ds = group.create_dataset(name, data=data)
    ds.attrs["unit"] = unit
    ds.attrs["description"] = description
    return ds


def save_result(result, path: str | Path) -> Path:
    """Write ``result`` to ``path`` (overwritten). Returns the path."""
    import numba

    from twinlift._version import __version__

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with h5py.File(path, "w") as f:
        f.attrs["format"] = FORMAT
        f.attrs["format_version"] = FORMAT_VERSION
        f.attrs["twinlift_version"] = __version__
        f.attrs["numpy_version"] = np.__version__
        f.attrs["numba_version"] = numba.__version__
        f.attrs["status"] = result.status
        f.attrs["partial"] = result.status != "completed"
        f.attrs["integrator"] = result.scenario.solver.integrator
        f.attrs["dt"] = result.scenario.solver.dt
        f.attrs["events_dropped"] = result.events_dropped
        f.attrs["scenario_toml"] = result.scenario.to_toml()
        f.attrs["created"] = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
        _dataset(f, "t", result.t, "s", "sample times")
        g = f.create_group("state")
        for name, view in result.states.items():
            _dataset(g, name, view, STATE_UNITS[name], f"reduced state: {name}")
        _dataset(f, "inputs", result.inputs, "N", "thrust forces u_1, u_2, inertial frame")
        _dataset(f, "tensions", result.tensions, "N", "cable tensions T_1, T_2")
        g = f.create_group("errors")
        for name, series in result.errors.items():
            _dataset(g, name, series, ERROR_UNITS[name], f"norm of the error {name}")
        g = f.create_group("reference")
        _dataset(g, "x_d", result.reference["x_d"], "m", "desired rod centre")
        _dataset(g, "q_r_d", result.reference["q_r_d"], "1", "desired rod direction")
        _dataset(f, "quad_positions", result.quad_positions, "m", "quadrotor positions")
        for name, (unit, description) in OPTIONAL_SERIES.items():
            series = getattr(result, name)
            if series is not None:
                _dataset(f, name, series, unit, description)
        events = np.array(
            [(e.kind, e.time, e.step, e.index, e.value, e.fatal, e.message) for e in result.events],
            dtype=[("kind", h5py.string_dtype()), ("time", "f8"), ("step", "i8"),
                   ("index", "i8"), ("value", "f8"), ("fatal", "?"),
                   ("message", h5py.string_dtype())])
        f.create_dataset("events", data=events, shape=(len(result.events),))
    return path


def read_archive(path: str | Path) -> dict:
    """The fields of the :class:`twinlift.Result` an archive written by :meth:`Result.save`
    holds, as keyword arguments (:func:`twinlift.load_result` builds the Result from them; this
    module stays below ``twinlift.result``, so the two do not import each other)."""
    from twinlift.errors import ScenarioError
    from twinlift.scenario import scenario_from_toml

    path = Path(path)
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise ScenarioError(f"{path}: not a readable HDF5 file ({exc})", field="<file>") from None
    with f:
        if f.attrs.get("format") != FORMAT:
            raise ScenarioError(f"{path}: not a twinlift run archive", field="<file>")
        scenario = scenario_from_toml(str(f.attrs["scenario_toml"]), source=f"{path}:/scenario")
        n = f["t"].shape[0]
        state = np.empty((n, 24))
        for name, start in STATE_FIELDS.items():
            state[:, start:start + 3] = f["state"][name][()]
        errors = np.stack([f["errors"][name][()] for name in ERROR_NAMES], axis=1) if n else \
            np.empty((0, len(ERROR_NAMES)))
        events = tuple(
            Event(_text(row["kind"]), float(row["time"]), int(row["step"]), int(row["index"]),
                  float(row["value"]), bool(row["fatal"]), _text(row["message"]))
            for row in f["events"][()])
        return dict(
            scenario=scenario, t=f["t"][()], state=state, inputs=f["inputs"][()],
            tensions=f["tensions"][()], error_array=errors,
            reference_array=np.stack([f["reference"]["x_d"][()], f["reference"]["q_r_d"][()]],
                                     axis=1),
            events=events, status=str(f.attrs["status"]),
            events_dropped=int(f.attrs.get("events_dropped", 0)),
            **{name: f[name][()] for name in OPTIONAL_SERIES if name in f})


def _text(v) -> str:
    return v.decode() if isinstance(v, bytes) else str(v)
