"""References read from CSV data, fitted by quintic smoothing splines."""

from __future__ import annotations

import functools
import math
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from twinlift.params import Frozen, NonNegativeReal, Real
from twinlift.reference._base import normalised_derivatives, strictly_increasing

_CSV_ALIASES = {"time": "t", "t": "t", "x": "x", "y": "y", "z": "z", "qx": "qx", "qy": "qy",
                "qz": "qz"}
#: degree of the smoothing splines (FITPACK's highest): derivatives 0..4 continuous
_SPLINE_DEGREE = 5


def _column_key(name: str) -> str:
    """``"x (m)"``, ``"X [m]"``, ``" x "`` -> ``"x"``: the name without its unit."""
    key = name.strip().lower()
    for opener in ("(", "["):
        if opener in key:
            key = key[: key.index(opener)].strip()
    return _CSV_ALIASES.get(key, key)


def read_trajectory_csv(path: str | Path, columns: tuple[str, ...]) -> np.ndarray:
    """Rows ``(t, *columns)`` of a CSV file with a header row: (n, 1+len(columns)).

    The header names the columns; a unit in parentheses or brackets is ignored
    (``t (s), x (m), y (m), z (m), qx, qy, qz``), ``time`` is accepted for ``t``, and lines
    starting with ``#`` are comments. Times must be strictly increasing. Errors are
    ``ValueError`` naming the file, the line or the column.
    """
    import csv

    path = Path(path)
    if not path.is_file():
        raise ValueError(f"path = '{path}': no such file (relative paths are resolved against the "
                         f"working directory, {Path.cwd()})")
    with path.open(newline="") as f:
        lines = [(i, row) for i, row in enumerate(csv.reader(f), start=1)
                 if row and any(c.strip() for c in row) and not row[0].lstrip().startswith("#")]
    if not lines:
        raise ValueError(f"path = '{path}': the file is empty (a header row t, x, y, z, ... and "
                         "data rows are expected)")
    header_line, header = lines[0]
    keys = [_column_key(c) for c in header]
    index = {}
    for name in ("t", *columns):
        if name not in keys:
            raise ValueError(f"path = '{path}': no column '{name}' in the header (line "
                             f"{header_line}: {', '.join(c.strip() for c in header)}); expected "
                             f"t, {', '.join(columns)}")
        index[name] = keys.index(name)
    rows = []
    for number, row in lines[1:]:
        try:
            rows.append([float(row[index[name]]) for name in ("t", *columns)])
        except (ValueError, IndexError):
            raise ValueError(f"path = '{path}', line {number}: expected numbers in the columns "
                             f"t, {', '.join(columns)}; got {','.join(row)!r}") from None
    data = np.array(rows, dtype=float).reshape(-1, 1 + len(columns))
    if data.shape[0] < _SPLINE_DEGREE + 3:
        raise ValueError(f"path = '{path}': {data.shape[0]} data rows; at least "
                         f"{_SPLINE_DEGREE + 3} are needed to fit a smoothing spline")
    if not np.all(np.isfinite(data)):
        bad = int(np.argmax(~np.all(np.isfinite(data), axis=1)))
        raise ValueError(f"path = '{path}', line {lines[1 + bad][0]}: non-finite value")
    steps = np.diff(data[:, 0])
    if not np.all(steps > 0.0):
        k = int(np.argmax(~(steps > 0.0)))
        raise ValueError(f"path = '{path}', line {lines[2 + k][0]}: time {data[k + 1, 0]} does not "
                         f"increase (previous {data[k, 0]}); times must be strictly increasing")
    return data


def _noise_estimate(y: np.ndarray) -> float:
    """Robust standard deviation of the noise in smooth, finely sampled data.

    For white noise of deviation σ, 6th differences have deviation σ √924 (``C(12, 6)``), while
    those of the smooth part scale with h⁶; the median absolute deviation makes the estimate
    robust to outliers.
    """
    d6 = np.diff(y, 6)
    if d6.size == 0:
        return 0.0
    return float(np.median(np.abs(d6 - np.median(d6))) / 0.6745 / math.sqrt(924.0))


@functools.lru_cache(maxsize=16)
def _smoothing_splines(samples: tuple, noise: float | None) -> tuple:
    """One quintic smoothing spline per data column (``scipy.interpolate.UnivariateSpline``)."""
    from scipy.interpolate import UnivariateSpline

    data = np.asarray(samples, dtype=float)
    t = data[:, 0]
    splines = []
    for column in data[:, 1:].T:
        sigma = _noise_estimate(column) if noise is None else noise
        if sigma <= 1e-10 * max(1.0, float(np.abs(column).max())):
            sigma = 0.0  # exact to rounding (e.g. exported from a run): interpolate
        splines.append(UnivariateSpline(t, column, k=_SPLINE_DEGREE, s=t.size * sigma**2))
    return tuple(splines)


def _evaluate_splines(splines, t_data_range, t: np.ndarray, order: int) -> np.ndarray:
    """Spline values and derivatives (n, order+1, m); held constant outside the data's range."""
    t0, t1 = t_data_range
    inside = (t >= t0) & (t <= t1)
    tc = np.clip(t, t0, t1)
    out = np.zeros((t.size, order + 1, len(splines)))
    for i, spline in enumerate(splines):
        out[:, 0, i] = spline(tc)
        for k in range(1, min(order, _SPLINE_DEGREE) + 1):
            out[:, k, i] = np.where(inside, spline(tc, nu=k), 0.0)
    return out


def _with_samples(data, columns: tuple[str, ...]):
    """Before-validator: read ``path`` into ``samples`` unless the samples are already there."""
    if isinstance(data, dict) and data.get("samples") is None and isinstance(data.get("path"), str):
        data = {**data, "samples": read_trajectory_csv(data["path"], columns).tolist()}
    return data


_CSV_NOISE_DOC = ("m (position) or 1 (direction): standard deviation of the measurement noise; "
                  "the spline's residual sum of squares is n noise^2; 0 interpolates; omitted: "
                  "estimated from 6th differences")


class CsvPosition(Frozen):
    """A rod-centre trajectory read from a CSV file (columns ``t, x, y, z``), **approximate**.

    Each coordinate is fitted by a quintic smoothing spline (SciPy ``UnivariateSpline``, k = 5)
    and differentiated: derivatives up to the 4th are continuous (the 5th is piecewise constant,
    higher ones zero). Derivatives of fitted data are estimates: their accuracy depends on the
    sampling rate and the noise, so the exact error dynamics of the controller hold only up to
    the fit's error. Outside the data's time range the trajectory holds the end point.

    The rows are read when the reference is validated and kept in ``samples``, so a scenario
    written back (and a run archive) carries its data and no longer needs the file.
    """

    kind: Literal["csv"] = "csv"
    path: str = Field(description="CSV file with a header row t, x, y, z (units in brackets "
                      "ignored); relative to the working directory")
    noise: NonNegativeReal | None = Field(None, description=_CSV_NOISE_DOC)
    samples: list[tuple[Real, Real, Real, Real]] | None = Field(
        None, description="rows (t s, x m, y m, z m) read from path")

    @model_validator(mode="before")
    @classmethod
    def _read(cls, data):
        return _with_samples(data, ("x", "y", "z"))

    @model_validator(mode="after")
    def _check_samples(self):
        _check_rows("samples", self.samples)
        return self

    def evaluate(self, t: np.ndarray, order: int = 4) -> np.ndarray:
        """``x_d`` and its derivatives (fitted) at times ``t`` (n,): (n, order+1, 3)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        splines = _smoothing_splines(tuple(self.samples), self.noise)
        return _evaluate_splines(splines, (self.samples[0][0], self.samples[-1][0]), t, order)


class CsvAttitude(Frozen):
    """A desired rod direction read from a CSV file (columns ``t, qx, qy, qz``), **approximate**.

    Each component of the (normalised) direction is fitted by a quintic smoothing spline and the
    fit is projected back onto the sphere, ``q̃_r = c/|c|``, with exact derivatives of the
    projection (as in :class:`WaypointAttitude`): ``q̃_r`` is exactly unit, its derivatives up to
    the 4th are continuous, and they are estimates of the data's. The same file may hold the
    position columns (see :class:`CsvPosition`).
    """

    kind: Literal["csv"] = "csv"
    path: str = Field(description="CSV file with a header row t, qx, qy, qz; relative to the "
                      "working directory")
    noise: NonNegativeReal | None = Field(None, description=_CSV_NOISE_DOC)
    samples: list[tuple[Real, Real, Real, Real]] | None = Field(
        None, description="rows (t s, qx, qy, qz) read from path")

    @model_validator(mode="before")
    @classmethod
    def _read(cls, data):
        return _with_samples(data, ("qx", "qy", "qz"))

    @model_validator(mode="after")
    def _check_samples(self):
        _check_rows("samples", self.samples)
        norms = np.linalg.norm(np.asarray(self.samples, dtype=float)[:, 1:], axis=1)
        if norms.min() == 0.0:
            raise ValueError(f"samples[{int(np.argmin(norms))}]: the direction (qx, qy, qz) is "
                             "zero")
        return self

    def evaluate(self, t: np.ndarray, order: int = 4) -> np.ndarray:
        """``q̃_r`` and its derivatives (fitted, exactly unit) at times ``t`` (n,)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        data = np.asarray(self.samples, dtype=float)
        data[:, 1:] /= np.linalg.norm(data[:, 1:], axis=1, keepdims=True)
        splines = _smoothing_splines(tuple(map(tuple, data)), self.noise)
        chord = _evaluate_splines(splines, (data[0, 0], data[-1, 0]), t, order)
        return normalised_derivatives(chord)


def _check_rows(name: str, rows) -> None:
    if rows is None:
        raise ValueError(f"{name}: give path (a CSV file) or the samples themselves")
    if len(rows) < _SPLINE_DEGREE + 3:
        raise ValueError(f"{name}: {len(rows)} rows; at least {_SPLINE_DEGREE + 3} are needed")
    strictly_increasing(f"{name} times", [row[0] for row in rows])
