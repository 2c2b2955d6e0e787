"""Named, zero-copy views of the engine's flat state arrays (:mod:`twinlift.layout`).

A :class:`State` wraps one float64 array in one of three layouts and names its slots; every
field is a view into that array (reading and writing it reads and writes the array), and
:meth:`State.from_array` / :meth:`State.to_array` copy nothing. A leading batch axis is allowed:
an array of shape ``(N, n)`` gives fields of shape ``(N, 3)``, ``(N, 2, 3, 3)`` ...

Layouts (``docs/controller.md`` has the table of frames and units):

``"reduced"`` (24): the taut-cable model of ``docs/equations.md`` §3::

    x_r (m) | v_r (m/s) | q_r (-) | omega_r (rad/s) | q_1 | omega_1 | q_2 | omega_2

``"elastic"`` (24): maximal coordinates, §2::

    x_Q1 (m) | v_Q1 (m/s) | x_Q2 | v_Q2 | x_r | v_r | q_r | omega_r

``"full"`` (48): a reduced or elastic plant part (``plant=``) followed by the attitude layer's
``R_1`` (9, row-major) | ``Omega_1`` (3) | ``R_2`` | ``Omega_2``.

Every vector is in the world (inertial) frame except ``Omega`` (body frame of ``R_j``). ``q_r``
is the unit vector from rod end 1 to rod end 2; ``q_j`` the unit vector from quadrotor j down to
rod end j; ``R_j`` maps body coordinates to world coordinates (its third column is the thrust
axis). The angular velocities ``omega_*`` are world-frame and tangent to their unit vector.
"""

from __future__ import annotations

import numpy as np

from twinlift.errors import ScenarioError
from twinlift.layout import (
    ELASTIC_STATE_FIELDS,
    F_R_1,
    FULL_SIZE,
    STATE_FIELDS,
    STATE_SIZE,
)

__all__ = ["State", "KINDS", "PLANTS"]

#: layout name -> number of slots
KINDS: dict[str, int] = {"reduced": STATE_SIZE, "elastic": STATE_SIZE, "full": FULL_SIZE}
#: the plant parts a "full" state can hold
PLANTS: tuple[str, ...] = ("reduced", "elastic")
_VECTORS: dict[str, dict[str, int]] = {"reduced": STATE_FIELDS, "elastic": ELASTIC_STATE_FIELDS}


def writable(a, dtype=np.float64) -> np.ndarray:
    """``a`` as a C-contiguous, writeable array of ``dtype`` (a copy only when it is not one).

    Numba's array type includes the layout and the read-only flag, so a read-only or strided
    input (a ``Result`` series, a ``Command`` field, a DataFrame's values) would compile every
    kernel it reaches a second time."""
    return np.require(a, dtype=dtype, requirements=("C", "W"))


def _checked_kind(kind: str, plant: str | None) -> tuple[str, str]:
    """``(kind, plant part)`` after checking both names; raises ScenarioError naming the field."""
    if kind not in KINDS:
        raise ScenarioError(f"kind = {kind!r}: unknown state layout; allowed: "
                            f"{', '.join(map(repr, KINDS))}", field="kind")
    if kind != "full":
        if plant not in (None, kind):
            raise ScenarioError(f"plant = {plant!r}: a {kind!r} state is its own plant part; "
                                f"give plant only with kind='full'", field="plant")
        return kind, kind
    plant = "reduced" if plant is None else plant
    if plant not in PLANTS:
        raise ScenarioError(f"plant = {plant!r}: unknown plant part; allowed: "
                            f"{', '.join(map(repr, PLANTS))}", field="plant")
    return kind, plant


class State:
    """A named view of one state array (reduced 24, elastic 24 or full 48 slots).

    Build it with :meth:`from_array` (zero-copy for a C-contiguous float64 array), :meth:`zeros`,
    or :meth:`twinlift.Plant.initial_state`. Fields (3-vectors, shape ``(..., 3)``):

    * reduced plant part: ``x_r, v_r, q_r, omega_r, q_1, omega_1, q_2, omega_2``;
    * elastic plant part: ``x_Q1, v_Q1, x_Q2, v_Q2, x_r, v_r, q_r, omega_r``;
    * full: the plant part's fields and ``R`` (..., 2, 3, 3), ``Omega`` (..., 2, 3).

    Assigning a field (``s.v_r = (0, 0, 1)``) writes into the array.
    """

    __slots__ = ("_a", "kind", "plant")

    def __init__(self, array: np.ndarray, kind: str = "reduced", plant: str | None = None):
        kind, plant = _checked_kind(kind, plant)
        a = np.asarray(array, dtype=np.float64)
        n = KINDS[kind]
        if a.ndim not in (1, 2) or a.shape[-1] != n:
            raise ScenarioError(f"state: shape {a.shape} does not fit the {kind!r} layout; "
                                f"allowed: ({n},) or (N, {n})", field="state")
        if not a.flags.c_contiguous:
            raise ScenarioError(f"state: a {kind!r} state must be one C-contiguous array "
                                f"(got strides {a.strides}); pass np.ascontiguousarray(a)",
                                field="state")
        object.__setattr__(self, "_a", a)
        object.__setattr__(self, "kind", kind)
        object.__setattr__(self, "plant", plant)

    # ---------------------------------------------------------------- construction
    @classmethod
    def from_array(cls, array, kind: str = "reduced", plant: str | None = None) -> State:
        """A view of ``array`` (n,) or (N, n): no copy when it is C-contiguous float64 (lists
        and other dtypes are converted once)."""
        return cls(array, kind, plant)

    @classmethod
    def zeros(cls, kind: str = "reduced", plant: str | None = None,
              batch: int | None = None) -> State:
        """An all-zero state (``batch`` rows if given)."""
        kind, plant = _checked_kind(kind, plant)
        shape = (KINDS[kind],) if batch is None else (int(batch), KINDS[kind])
        return cls(np.zeros(shape), kind, plant)

    def to_array(self) -> np.ndarray:
        """The underlying array itself (no copy): (n,) or (N, n)."""
        return self._a

    def copy(self) -> State:
        """A State over a copy of the array."""
        return State(self._a.copy(), self.kind, self.plant)

    # ---------------------------------------------------------------- names
    @property
    def size(self) -> int:
        """Number of slots of one state (24 or 48)."""
        return KINDS[self.kind]

    @property
    def fields(self) -> tuple[str, ...]:
        """The field names of this layout, in storage order."""
        names = tuple(_VECTORS[self.plant])
        return (*names, "R", "Omega") if self.kind == "full" else names

    def as_dict(self) -> dict[str, np.ndarray]:
        """Field name -> view."""
        return {name: getattr(self, name) for name in self.fields}

    def _vector(self, name: str) -> np.ndarray:
        start = _VECTORS[self.plant].get(name)
        if start is None:
            raise AttributeError(f"a {self._label()} state has no field {name!r}; fields: "
                                 f"{', '.join(self.fields)}")
        return self._a[..., start:start + 3]

    def _label(self) -> str:
        return self.kind if self.kind != "full" else f"full ({self.plant} plant)"

    def _attitude_block(self) -> np.ndarray:
        if self.kind != "full":
            raise AttributeError(f"a {self._label()} state has no attitude block (R, Omega): "
                                 "use kind='full'")
        return self._a[..., F_R_1:FULL_SIZE].reshape(*self._a.shape[:-1], 2, 12)

    @property
    def R(self) -> np.ndarray:
        """(..., 2, 3, 3) attitudes R_1, R_2 (body -> world), a view of the row-major slots."""
        block = self._attitude_block()
        out = block[..., :9].view()
        out.shape = (*block.shape[:-1], 3, 3)  # a view or an error, never a silent copy
        return out

    @R.setter
    def R(self, value) -> None:
        self.R[...] = value

    @property
    def Omega(self) -> np.ndarray:
        """(..., 2, 3) body angular velocities Omega_1, Omega_2 (rad/s, body frame)."""
        return self._attitude_block()[..., 9:12]

    @Omega.setter
    def Omega(self, value) -> None:
        self.Omega[...] = value

    def __getattr__(self, name: str) -> np.ndarray:
        if name.startswith("_") or name in ("kind", "plant"):
            raise AttributeError(name)
        return self._vector(name)

    def __setattr__(self, name: str, value) -> None:
        if name in State.__slots__:
            raise AttributeError(f"State.{name} is read-only")
        if isinstance(getattr(type(self), name, None), property):
            object.__setattr__(self, name, value)
            return
        view = self._vector(name)
        try:
            view[...] = value
        except ValueError:
            raise ScenarioError(f"state.{name}: shape {np.shape(value)} does not fit "
                                f"{view.shape}", field=f"state.{name}") from None

    def __repr__(self) -> str:
        shape = "" if self._a.ndim == 1 else f", batch={self._a.shape[0]}"
        return f"State(kind={self.kind!r}, plant={self.plant!r}{shape})"
