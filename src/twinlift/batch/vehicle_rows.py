"""Each sample's own vehicle and sensors: the ``vehicle.*`` and ``sensors.*`` columns of a table.

A sample table may vary what lies between the controller and the plant (``docs/vehicle.md``):

``vehicle.<knob>``
    ``thrust_min``, ``thrust_max`` (N), ``max_tilt`` (rad), ``motor_time_constant`` (s),
    ``control_rate`` (Hz, a divisor of ``1/solver.dt``), ``delay`` (s, a multiple of
    ``solver.dt``);
``sensors.<channel>.noise``, ``sensors.<channel>.bias``
    the standard deviations of a measured channel (``twinlift.layout.SENSOR_CHANNELS``);
``sensors.seed``
    the seed of the sample's measurement noise and bias.

A column replaces the scenario's value for its sample; the rest of ``[vehicle]`` and
``[sensors]`` stays the scenario's. Each row is validated as the scenario's own tables are
(``VehicleOptions``, ``SensorOptions``) and becomes the (VEH_SIZE,) array
:func:`twinlift.engine.compile.vehicle_array` gives a scenario with those tables (with the
scenario's ``[estimator]``, whose gains follow the row's noise and control rate), so that a
sample runs in the batch exactly as :func:`twinlift.simulate` runs its scenario
(:func:`twinlift.batch.sample_scenario`).

One exception: when some samples have a vehicle or sensors and others the ideal one, the whole
batch runs the held-input vehicle path (one compiled plant for all rows). An ideal row is then the
same model as ``simulate`` of its scenario, which takes the reduced plant, but not the same bits;
:func:`twinlift.batch.sample_scenario` says so in its notes.
"""

from __future__ import annotations

import re

import numpy as np

from twinlift.errors import ScenarioError
from twinlift.layout import SENSOR_CHANNELS, V_ON, VEH_SIZE
from twinlift.sampling import VEHICLE_KNOBS

#: regular expressions of the column names of this module
COLUMN_PATTERNS = (rf"vehicle\.({'|'.join(VEHICLE_KNOBS)})",
                   rf"sensors\.({'|'.join(SENSOR_CHANNELS)})\.(noise|bias)", r"sensors\.seed")


def is_vehicle_column(column: str) -> bool:
    """Whether ``column`` is one of the ``vehicle.*`` / ``sensors.*`` columns."""
    return any(re.fullmatch(p, column) for p in COLUMN_PATTERNS)


def _row_tables(scenario, values: dict[str, float]) -> tuple[dict, dict]:
    """The ``[vehicle]`` and ``[sensors]`` dicts of the scenario with a row's ``values``."""
    vehicle = scenario.vehicle.model_dump()
    sensors = scenario.sensors.model_dump()
    for column, value in values.items():
        group, _, rest = column.partition(".")
        if group == "vehicle":
            vehicle[rest] = value
        elif rest == "seed":
            sensors["seed"] = int(value)
        else:
            channel, kind = rest.split(".")
            sensors[channel] = {**sensors[channel], kind: value}
    return vehicle, sensors


def vehicle_rows(scenario, samples) -> np.ndarray:
    """(N, VEH_SIZE) vehicle arrays of a sample table (the scenario's own where no column).

    Raises :class:`ScenarioError` naming the sample and the column of a value its table would
    refuse (a ``control_rate`` that does not divide the plant rate, a ``thrust_max`` below
    ``thrust_min``, …), and when a row needs the vehicle path but the integrator holds nothing
    (``rk4``, adaptive).
    """
    from pydantic import ValidationError

    from twinlift.engine.compile import vehicle_array, vehicle_array_of
    from twinlift.scenario import SensorOptions, VehicleOptions

    n = len(samples)
    nominal = vehicle_array(scenario)
    columns = [str(c) for c in samples.columns if is_vehicle_column(str(c))]
    if not columns:
        return np.ascontiguousarray(np.tile(nominal, (n, 1)))
    values = np.column_stack([samples[c].to_numpy(float) for c in columns])
    out = np.empty((n, VEH_SIZE))
    made: dict[tuple, np.ndarray] = {}
    dt = scenario.solver.dt
    for i in range(n):
        key = tuple(values[i])
        if key not in made:
            vehicle, sensors = _row_tables(scenario, dict(zip(columns, key, strict=True)))
            try:
                v = VehicleOptions.model_validate(vehicle)
                s = SensorOptions.model_validate(sensors)
                v.to_array(dt)  # the rate and delay fit the step
            except (ValidationError, ValueError) as exc:
                message = (exc.errors()[0]["msg"] if isinstance(exc, ValidationError)
                           else str(exc)).removeprefix("Value error, ")
                raise ScenarioError(f"sample {samples.index[i]}: {message} (columns "
                                    f"{', '.join(columns)})", field=columns[0]) from None
            made[key] = vehicle_array_of(v, s, scenario.estimator, dt)
        out[i] = made[key]
    if out[:, V_ON].any():
        out[:, V_ON] = 1.0  # one plant for the batch: the vehicle path (module docstring)
        integrator = scenario.solver.integrator
        if integrator not in ("euler", "rk4-zoh"):
            raise ScenarioError(f"samples: columns {', '.join(columns)} give samples a vehicle "
                                f"or sensors, which hold their inputs over each step; "
                                f"solver.integrator = {integrator!r}, allowed: 'euler', "
                                f"'rk4-zoh'", field="solver.integrator")
    return np.ascontiguousarray(out)


def vehicle_changes(scenario, row) -> dict[str, object]:
    """The ``Scenario.replace`` changes that give a scenario one row's vehicle and sensors
    (``row``: a one-row DataFrame)."""
    columns = [str(c) for c in row.columns if is_vehicle_column(str(c))]
    if not columns:
        return {}
    values = {c: float(row[c].iloc[0]) for c in columns}
    vehicle, sensors = _row_tables(scenario, values)
    changes: dict[str, object] = {}
    if any(c.startswith("vehicle.") for c in columns):
        changes["vehicle"] = vehicle
    if any(c.startswith("sensors.") for c in columns):
        changes["sensors"] = sensors
    return changes


__all__ = ["COLUMN_PATTERNS", "is_vehicle_column", "vehicle_changes",
           "vehicle_rows"]
