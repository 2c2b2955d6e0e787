"""Desired rod trajectories with analytic derivatives (``docs/equations.md`` §4, "Desired inputs").

A position reference gives ``x_d(t)`` and its derivatives up to any order (the controller needs
the 4th, the snap; the 6th stays available for an exact attitude-layer feed-forward). An attitude
reference gives the unit curve ``q̃_r(t)`` and its derivatives up to the 4th.

Every reference is a frozen, validated model with ``evaluate(t, order) -> (n, order+1, 3)``;
:func:`sample_reference` samples both on the simulation's time grid *before* the loop
(DESIGN.md, data flow), so any source runs at full speed inside the kernel.

The kinds live in :mod:`~twinlift.reference.analytic` (closed-form curves),
:mod:`~twinlift.reference.splines` (through waypoints) and :mod:`~twinlift.reference.data`
(fitted to CSV data); this module holds the unions that select them and re-exports them all.
"""

from __future__ import annotations

from typing import Annotated

import numpy as np
from pydantic import Field

from twinlift.params import Frozen
from twinlift.reference.analytic import (
    ConstantAttitude,
    LissajousPosition,
    RotatingAttitude,
    SetpointPosition,
    SinesPosition,
)
from twinlift.reference.data import CsvAttitude, CsvPosition, read_trajectory_csv
from twinlift.reference.splines import MinimumSnapPosition, WaypointAttitude

# --------------------------------------------------------------------------------------------
# the discriminated unions: the key ``kind`` selects the class
# --------------------------------------------------------------------------------------------

PositionReference = Annotated[LissajousPosition | SinesPosition | SetpointPosition
                              | MinimumSnapPosition | CsvPosition, Field(discriminator="kind")]

AttitudeReference = Annotated[ConstantAttitude | RotatingAttitude | WaypointAttitude | CsvAttitude,
                              Field(discriminator="kind")]


class Reference(Frozen):
    """The desired rod motion: centre position and direction."""

    position: PositionReference
    attitude: AttitudeReference


def sample_reference(reference: Reference, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sample ``x_d`` and ``q̃_r`` with derivatives 0..4 on the grid ``t`` (n,).

    Returns ``(xd, qd)``, each (n, 5, 3) C-contiguous float64, the layout the kernels read.
    """
    xd = np.ascontiguousarray(reference.position.evaluate(t, 4))
    qd = np.ascontiguousarray(reference.attitude.evaluate(t, 4))
    return xd, qd


__all__ = [
    "AttitudeReference",
    "ConstantAttitude",
    "CsvAttitude",
    "CsvPosition",
    "LissajousPosition",
    "MinimumSnapPosition",
    "PositionReference",
    "Reference",
    "RotatingAttitude",
    "SetpointPosition",
    "SinesPosition",
    "WaypointAttitude",
    "read_trajectory_csv",
    "sample_reference",
]
