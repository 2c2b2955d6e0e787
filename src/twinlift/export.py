"""CSV export of a run, for spreadsheets: one file per group of time series.

:func:`export_csv` writes into a folder (``twinlift export RUN.h5 --csv DIR``)::

    states.csv      t, x_r, v_r, q_r, omega_r, q_1, omega_1, q_2, omega_2 (x, y, z each)
    errors.csv      t, e_x, e_v, e_qr, e_wr, e_q1, e_w1, e_q2, e_w2 (norms)
    forces.csv      t, u1 and u2 (x, y, z), |u1|, |u2|, T1, T2
    reference.csv   t, x, y, z (desired rod centre), qx, qy, qz (desired rod direction)
    quadrotors.csv  t, x_Q1 and x_Q2 (x, y, z)
    attitudes.csv   t, R1 and R2 row by row (R1_11 ... R2_33) — only for runs with attitudes
    events.csv      kind, time, step, index, value, fatal, message
    scenario.toml   the scenario as run

Every file has one header row; each column is named with its unit in parentheses,
``x_r_x (m)``, ``e_wr (rad/s)``, ``(-)`` for dimensionless. Numbers are written with the
shortest text that reads back to the same float64. ``reference.csv`` uses the column names of
the ``csv`` references (``twinlift.reference.CsvPosition`` / ``CsvAttitude``), so a run's
reference can be flown again from it.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["export_csv"]

STATE_UNITS = {"x_r": "m", "v_r": "m/s", "q_r": "-", "omega_r": "rad/s", "q_1": "-",
               "omega_1": "rad/s", "q_2": "-", "omega_2": "rad/s"}
ERROR_UNITS = {"e_x": "m", "e_v": "m/s", "e_qr": "-", "e_wr": "rad/s", "e_q1": "-",
               "e_w1": "rad/s", "e_q2": "-", "e_w2": "rad/s"}
_AXES = ("x", "y", "z")


def _write_table(path: Path, header: Sequence[str], columns: Sequence[np.ndarray]) -> Path:
    data = np.column_stack([np.asarray(c, dtype=float).reshape(len(c), -1) for c in columns]) \
        if columns else np.empty((0, 0))
    if data.shape[1] != len(header):
        raise ValueError(f"{path.name}: {len(header)} column names for {data.shape[1]} columns")
    with path.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        for row in data.tolist():
            writer.writerow([repr(v) for v in row])
    return path


def _vector_names(name: str, unit: str) -> list[str]:
    return [f"{name}_{a} ({unit})" for a in _AXES]


#: every file :func:`export_csv` may write (``attitudes.csv`` only for runs with the attitude
#: layer, ``scenario.toml`` only for a result that carries its scenario)
EXPORT_FILES = ("states.csv", "errors.csv", "forces.csv", "reference.csv", "quadrotors.csv",
                "attitudes.csv", "events.csv", "scenario.toml")


def export_csv(result_or_path: Any, out_dir: str | Path) -> list[Path]:
    """Write the CSV files of a run (a ``Result`` or the path of its archive) into ``out_dir``.

    Returns the paths written. A missing or invalid archive raises ``twinlift.ScenarioError``.
    """
    if isinstance(result_or_path, str | Path):
        from twinlift.result import load_result

        result = load_result(result_or_path)
    else:
        result = result_or_path
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t = np.asarray(result.t, dtype=float)
    time = "t (s)"
    written = []

    states = result.states
    header, columns = [time], [t]
    for name, unit in STATE_UNITS.items():
        header += _vector_names(name, unit)
        columns.append(states[name])
    written.append(_write_table(out / "states.csv", header, columns))

    errors = result.errors
    written.append(_write_table(out / "errors.csv",
                                [time] + [f"{k} ({u})" for k, u in ERROR_UNITS.items()],
                                [t] + [errors[k] for k in ERROR_UNITS]))

    u = np.asarray(result.inputs, dtype=float)
    tensions = np.asarray(result.tensions, dtype=float)
    written.append(_write_table(
        out / "forces.csv",
        [time, *_vector_names("u1", "N"), *_vector_names("u2", "N"), "|u1| (N)", "|u2| (N)",
         "T1 (N)", "T2 (N)"],
        [t, u[:, 0], u[:, 1], np.linalg.norm(u, axis=2), tensions]))

    ref = result.reference
    written.append(_write_table(out / "reference.csv",
                                [time, "x (m)", "y (m)", "z (m)", "qx (-)", "qy (-)", "qz (-)"],
                                [t, ref["x_d"], ref["q_r_d"]]))

    quads = np.asarray(result.quad_positions, dtype=float)
    written.append(_write_table(out / "quadrotors.csv",
                                [time, *_vector_names("x_Q1", "m"), *_vector_names("x_Q2", "m")],
                                [t, quads[:, 0], quads[:, 1]]))

    attitudes = getattr(result, "attitudes", None)
    if attitudes is not None:
        R = np.asarray(attitudes, dtype=float).reshape(t.size, 2, 9)
        names = [f"R{j}_{r}{c} (-)" for j in (1, 2) for r in (1, 2, 3) for c in (1, 2, 3)]
        written.append(_write_table(out / "attitudes.csv", [time, *names],
                                    [t, R[:, 0], R[:, 1]]))

    path = out / "events.csv"
    with path.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["kind", "time (s)", "step", "index", "value", "fatal", "message"])
        for e in result.events:
            writer.writerow([e.kind, repr(float(e.time)), e.step, e.index, repr(float(e.value)),
                             str(bool(e.fatal)).lower(), e.message])
    written.append(path)

    scenario = getattr(result, "scenario", None)
    if scenario is not None and hasattr(scenario, "to_toml"):
        path = out / "scenario.toml"
        path.write_text(scenario.to_toml())
        written.append(path)
    return written
