"""The MJCF of a scenario's system and the map between twinlift's state and MuJoCo's.

:func:`model_xml` writes the plant of ``docs/equations.md`` §2 (elastic cables in maximal
coordinates, optionally the SO(3) attitude layer of §2/§5) as a MuJoCo model:

* three bodies: ``quad1``, ``quad2`` and ``rod``. The rod is a free body (mass ``m_r``,
  inertia ``diag(ROD_AXIAL_FRACTION·J_r, J_r, J_r)`` about its centre, its body x axis along
  ``q_r``), with sites ``rod_end1``/``rod_end2`` at ``∓L_r`` on that axis. A quadrotor is a
  point mass on three slide joints when the attitude layer is off, and a free body with
  inertia ``J_Q`` when it is on; its site ``quadj`` is at its centre of mass;
* two spatial tendons ``cable1``, ``cable2`` from the quadrotor's site to the rod end, whose
  length is ``l_j`` of §2. Bilateral cables (the paper's law ``T = k (l − L_c) + c l̇``) are
  the tendons' own spring and damper (``stiffness = k``, ``springlength = L_c``,
  ``damping = c``). Tension-only cables (``T = max(0, k (l − L_c) + c l̇)``) cannot be a
  tendon spring: a dead band (``springlength = "0 L_c"``) removes the spring's push but not the
  damper's, and it cannot clip the *sum* at zero. They are therefore a ``general`` actuator on
  the tendon with an affine bias ``−k (l − L_c) − c l̇`` and ``forcerange = [−∞, 0]``: MuJoCo
  clamps the actuator force, so the force is exactly ``−max(0, k (l − L_c) + c l̇)`` along the
  tendon, evaluated at every integrator stage like the rest of the model;
* actuators for the inputs: point masses get three world-axis force motors each
  (``ux1 uy1 uz1 ux2 uy2 uz2``, the thrust vector ``u_j``); SO(3) quadrotors get a thrust motor
  along the body z axis of their site (``f1``, ``f2``) and three body-moment motors
  (``Mx1 … Mz2``), so the force ``f_j R_j e3`` turns with the body inside a step;
* options: gravity ``(0, 0, −g)``, ``integrator = "RK4"``, ``timestep = solver.dt``, no
  joint damping or armature, and geoms that collide with nothing (``contype = conaffinity =
  0``): the bare model has no contacts.

The rod's axial inertia only has to be positive for MuJoCo; every force on the rod acts at a
point of its axis (or at its centre), so no torque about the axis exists and the axial spin
stays at round-off. Since the transverse inertia is isotropic the axis motion does not
depend on that spin (the world-frame equation of ``q_r`` involves it only through the axial
angular momentum, ``1e-6 J_r`` times a round-off rate). The map of the states below drops the
axial spin and fixes the rod's angle about its axis.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from twinlift.errors import ScenarioError
from twinlift.geometry import cross, tangent, unit, vec
from twinlift.layout import (
    E_Q_R,
    E_V_Q1,
    E_V_Q2,
    E_V_R,
    E_W_R,
    E_X_Q1,
    E_X_Q2,
    E_X_R,
    F_R_1,
    FULL_SIZE,
)

__all__ = ["model_xml", "require_mujoco", "MujocoMissingError", "StateMap", "ROD_AXIAL_FRACTION",
           "INSTALL_HINT"]

#: rod inertia about its own axis, as a fraction of the transverse J_r (any small positive)
ROD_AXIAL_FRACTION = 1e-6
#: the one-line hint of every "mujoco is missing" error
INSTALL_HINT = "pip install 'twinlift[mujoco]'"
#: the actuator-force bound that stands for "unbounded" in a tension-only cable (N)
_UNBOUNDED = 1e10


class MujocoMissingError(ScenarioError, ImportError):
    """``engine = "mujoco"`` without the ``mujoco`` package: a :class:`ScenarioError` (the CLI
    exits 2 with its one line) that is also an :class:`ImportError`."""


def require_mujoco():
    """The ``mujoco`` module, or :class:`MujocoMissingError` saying how to install it."""
    try:
        import mujoco
    except ImportError:
        raise MujocoMissingError("engine = 'mujoco': the MuJoCo bindings are not installed; "
                                 f"{INSTALL_HINT}", field="engine") from None
    return mujoco


def check_supported(sc) -> None:
    """Raise :class:`ScenarioError` for a scenario MuJoCo's model cannot express.

    The plant must be ``model = "elastic"``: the reduced model's rigid cables are holonomic
    constraints of fixed length, which the tendons here (springs) are not; mapping them to stiff
    tendons would change the model and need a much smaller step, so it is refused.
    """
    if sc.model != "elastic":
        raise ScenarioError(f"model = {sc.model!r}: engine = 'mujoco' simulates elastic cables "
                            "(spatial tendons); allowed: 'elastic' (set model = \"elastic\" and "
                            "the [cable] table)", field="model")


def _f(x: float) -> str:
    """A float in MJCF, exactly (17 significant digits round-trip a double)."""
    return repr(float(x))


def _vec(v) -> str:
    return " ".join(_f(x) for x in v)


def _quad_body(j: int, m_Q: float, J_Q: np.ndarray, attitude: bool) -> str:
    size = 0.12
    if attitude:
        J = np.asarray(J_Q, dtype=float)
        inertia = (f'<inertial pos="0 0 0" mass="{_f(m_Q)}" fullinertia="'
                   f'{_vec((J[0, 0], J[1, 1], J[2, 2], J[0, 1], J[0, 2], J[1, 2]))}"/>')
        joints = f'<freejoint name="quad{j}"/>'
    else:  # a point mass: the rotational inertia is never used (no rotational joint)
        inertia = f'<inertial pos="0 0 0" mass="{_f(m_Q)}" diaginertia="1e-3 1e-3 1e-3"/>'
        joints = "".join(f'<joint name="quad{j}_{a}" type="slide" axis="{axis}"/>'
                         for a, axis in (("x", "1 0 0"), ("y", "0 1 0"), ("z", "0 0 1")))
    return (f'    <body name="quad{j}">\n      {joints}\n      {inertia}\n'
            f'      <geom type="box" size="{size} {size} 0.02" rgba="0.2 0.4 0.8 1" mass="0" '
            f'contype="0" conaffinity="0"/>\n'
            f'      <site name="quad{j}" pos="0 0 0" size="0.01"/>\n    </body>\n')


def _rod_body(m_r: float, L_r: float, J_r: float) -> str:
    return ('    <body name="rod">\n      <freejoint name="rod"/>\n'
            f'      <inertial pos="0 0 0" mass="{_f(m_r)}" diaginertia="'
            f'{_vec((ROD_AXIAL_FRACTION * J_r, J_r, J_r))}"/>\n'
            f'      <geom name="rod" type="capsule" fromto="{_f(-L_r)} 0 0 {_f(L_r)} 0 0" '
            'size="0.02" rgba="0.8 0.5 0.2 1" mass="0" contype="0" conaffinity="0"/>\n'
            f'      <site name="rod_end1" pos="{_f(-L_r)} 0 0" size="0.01"/>\n'
            f'      <site name="rod_end2" pos="{_f(L_r)} 0 0" size="0.01"/>\n    </body>\n')


def model_xml(sc) -> str:
    """The MJCF (a string) of the system of scenario ``sc`` (``model = "elastic"``).

    See the module docstring for what it holds; the physical parameters are the plant's
    (``[params]``), the cable constants those of ``[cable]`` (``docs/equations.md`` §1–§2),
    the step ``solver.dt``. Raises :class:`ScenarioError` for ``model = "reduced"``.
    """
    check_supported(sc)
    p = sc.params
    k, c = sc.cable.stiffness_and_damping(p.m_Q)
    attitude = bool(sc.attitude.enabled)
    tension_only = bool(sc.cable.tension_only)
    J_r = float(p.to_array()[4])
    bodies = (_quad_body(1, p.m_Q, p.J_Q, attitude) + _quad_body(2, p.m_Q, p.J_Q, attitude)
              + _rod_body(p.m_r, p.L_r, J_r))
    spring = "" if tension_only else \
        f' stiffness="{_f(k)}" springlength="{_f(p.L_c)}" damping="{_f(c)}"'
    tendons = "".join(
        f'    <spatial name="cable{j}"{spring} width="0.005">\n'
        f'      <site site="quad{j}"/>\n      <site site="rod_end{j}"/>\n    </spatial>\n'
        for j in (1, 2))
    actuators = []
    for j in (1, 2):
        if attitude:
            actuators.append(f'    <motor name="f{j}" site="quad{j}" gear="0 0 1 0 0 0"/>')
            actuators += [f'    <motor name="M{a}{j}" site="quad{j}" gear="{gear}"/>'
                          for a, gear in (("x", "0 0 0 1 0 0"), ("y", "0 0 0 0 1 0"),
                                          ("z", "0 0 0 0 0 1"))]
        else:
            actuators += [f'    <motor name="u{a}{j}" joint="quad{j}_{a}"/>' for a in "xyz"]
    if tension_only:  # force along the tendon: -max(0, k (l - L_c) + c l_dot)
        for j in (1, 2):
            actuators.append(
                f'    <general name="cable{j}" tendon="cable{j}" gainprm="0" biastype="affine" '
                f'biasprm="{_f(k * p.L_c)} {_f(-k)} {_f(-c)}" forcelimited="true" '
                f'forcerange="{_f(-_UNBOUNDED)} 0"/>')
    return (f'<mujoco model="twinlift {sc.name}">\n'
            '  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>\n'
            f'  <option timestep="{_f(sc.solver.dt)}" gravity="0 0 {_f(-p.g)}" '
            'integrator="RK4"/>\n'
            '  <worldbody>\n' + bodies + '  </worldbody>\n'
            '  <tendon>\n' + tendons + '  </tendon>\n'
            '  <actuator>\n' + "\n".join(actuators) + '\n  </actuator>\n'
            '</mujoco>\n')


# =============================================================================================
# states: twinlift's full 48 slots <-> MuJoCo's qpos, qvel
# =============================================================================================


@njit(cache=True)
def _quat_from_matrix(R, out):
    """Unit quaternion (w, x, y, z) of a rotation matrix ``R`` (3, 3) into ``out`` (4,)
    (Shepperd's method: the largest of w, x, y, z first)."""
    t = R[0, 0] + R[1, 1] + R[2, 2]
    if t > 0.0:
        s = 2.0 * np.sqrt(t + 1.0)
        out[0] = 0.25 * s
        out[1] = (R[2, 1] - R[1, 2]) / s
        out[2] = (R[0, 2] - R[2, 0]) / s
        out[3] = (R[1, 0] - R[0, 1]) / s
    else:
        i = 0
        if R[1, 1] > R[i, i]:
            i = 1
        if R[2, 2] > R[i, i]:
            i = 2
        j = (i + 1) % 3
        k = (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        out[0] = (R[k, j] - R[j, k]) / s
        out[1 + i] = 0.25 * s
        out[1 + j] = (R[j, i] + R[i, j]) / s
        out[1 + k] = (R[k, i] + R[i, k]) / s
    n = np.sqrt(out[0] ** 2 + out[1] ** 2 + out[2] ** 2 + out[3] ** 2)
    for c in range(4):
        out[c] /= n


@njit(cache=True)
def _matrix_from_quat(q, R):
    """Rotation matrix ``R`` (3, 3) of a quaternion ``q`` (w, x, y, z), normalised first (as
    MuJoCo's kinematics does)."""
    n = np.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2 + q[3] ** 2)
    w, x, y, z = q[0] / n, q[1] / n, q[2] / n, q[3] / n
    R[0, 0] = 1 - 2 * (y * y + z * z)
    R[0, 1] = 2 * (x * y - w * z)
    R[0, 2] = 2 * (x * z + w * y)
    R[1, 0] = 2 * (x * y + w * z)
    R[1, 1] = 1 - 2 * (x * x + z * z)
    R[1, 2] = 2 * (y * z - w * x)
    R[2, 0] = 2 * (x * z - w * y)
    R[2, 1] = 2 * (y * z + w * x)
    R[2, 2] = 1 - 2 * (x * x + y * y)


def matrix_from_quat(q: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) of a quaternion (w, x, y, z) (normalised first, as MuJoCo does)."""
    R = np.empty((3, 3))
    _matrix_from_quat(np.asarray(q, dtype=float), R)
    return R


@njit(cache=True)
def _rod_quat(q_r, out):
    """The shortest rotation taking e1 to ``q_r`` as a quaternion (w, x, y, z) into ``out``."""
    n = np.sqrt(q_r[0] ** 2 + q_r[1] ** 2 + q_r[2] ** 2)
    c = q_r[0] / n  # e1 . q
    if c < -1.0 + 1e-12:  # q = -e1: half a turn about e3
        out[0], out[1], out[2], out[3] = 0.0, 0.0, 0.0, 1.0
        return
    w, y, z = 1.0 + c, -q_r[2] / n, q_r[1] / n  # (1 + e1.q, e1 x q), then normalised
    m = np.sqrt(w * w + y * y + z * z)
    out[0], out[1], out[2], out[3] = w / m, 0.0, y / m, z / m


@njit(cache=True)
def _to_mujoco(X, qpos, qvel, quad_q, quad_v, rod_q, rod_v, attitude):
    """Kernel of :meth:`StateMap.to_mujoco` (see there)."""
    R = np.empty((3, 3))
    quat = np.empty(4)
    for j in range(2):
        ix = E_X_Q1 if j == 0 else E_X_Q2
        iv = E_V_Q1 if j == 0 else E_V_Q2
        a = quad_q[j]
        b = quad_v[j]
        for c in range(3):
            qpos[a + c] = X[ix + c]
            qvel[b + c] = X[iv + c]
        if attitude:
            base = F_R_1 + 12 * j
            # Gram-Schmidt of the rows (the engine's retraction): a stage is off SO(3)
            r0 = unit(vec(X, base))
            r1 = unit(tangent(r0, vec(X, base + 3)))
            r2 = cross(r0, r1)
            for c in range(3):
                R[0, c] = r0[c]
                R[1, c] = r1[c]
                R[2, c] = r2[c]
            _quat_from_matrix(R, quat)
            for c in range(4):
                qpos[a + 3 + c] = quat[c]
            for c in range(3):
                qvel[b + 3 + c] = X[base + 9 + c]
    _rod_quat(X[E_Q_R:E_Q_R + 3], quat)
    _matrix_from_quat(quat, R)
    w = vec(X, E_W_R)
    for c in range(3):
        qpos[rod_q + c] = X[E_X_R + c]
        qvel[rod_v + c] = X[E_V_R + c]
        qvel[rod_v + 3 + c] = R[0, c] * w[0] + R[1, c] * w[1] + R[2, c] * w[2]  # R^T w
    for c in range(4):
        qpos[rod_q + 3 + c] = quat[c]
    qvel[rod_v + 3] = 0.0  # no spin about the rod's axis


@njit(cache=True)
def _from_mujoco(qpos, qvel, X, quad_q, quad_v, rod_q, rod_v, attitude):
    """Kernel of :meth:`StateMap.from_mujoco` (see there)."""
    R = np.empty((3, 3))
    for j in range(2):
        ix = E_X_Q1 if j == 0 else E_X_Q2
        iv = E_V_Q1 if j == 0 else E_V_Q2
        a = quad_q[j]
        b = quad_v[j]
        for c in range(3):
            X[ix + c] = qpos[a + c]
            X[iv + c] = qvel[b + c]
        if attitude:
            base = F_R_1 + 12 * j
            _matrix_from_quat(qpos[a + 3:a + 7], R)
            for r in range(3):
                for c in range(3):
                    X[base + 3 * r + c] = R[r, c]
            for c in range(3):
                X[base + 9 + c] = qvel[b + 3 + c]
    _matrix_from_quat(qpos[rod_q + 3:rod_q + 7], R)
    w_y = qvel[rod_v + 4]
    w_z = qvel[rod_v + 5]  # the axial spin qvel[rod_v + 3] is dropped
    for c in range(3):
        X[E_X_R + c] = qpos[rod_q + c]
        X[E_V_R + c] = qvel[rod_v + c]
        X[E_Q_R + c] = R[c, 0]
        X[E_W_R + c] = R[c, 1] * w_y + R[c, 2] * w_z


class StateMap:
    """Addresses of a compiled MuJoCo model of :func:`model_xml` and the two state maps.

    ``to_mujoco(X)`` -> ``(qpos, qvel)`` and ``from_mujoco(qpos, qvel)`` -> ``X`` (48,) for
    twinlift's full state of the elastic plant (``twinlift.layout``: ``x_Qj, v_Qj, x_r, v_r,
    q_r, ω_r`` in the world frame, then ``R_j`` row-major and body ``Ω_j`` when the attitude
    layer is on; zeros there otherwise). MuJoCo: free-joint ``qpos`` = position, quaternion
    (w, x, y, z); ``qvel`` = world linear velocity, *body-frame* angular velocity. So
    ``ω_r = R_rod Ω_rod`` and ``Ω_j`` maps as it is. The rod's axial spin is not a twinlift
    state: ``to_mujoco`` sets it to zero (``ω_r ⊥ q_r``), ``from_mujoco`` drops it.
    """

    def __init__(self, model, attitude: bool):
        mujoco = require_mujoco()
        self.attitude = bool(attitude)
        jid = lambda name: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)  # noqa: E731
        self.nq, self.nv = int(model.nq), int(model.nv)
        self.rod_q = int(model.jnt_qposadr[jid("rod")])
        self.rod_v = int(model.jnt_dofadr[jid("rod")])
        if self.attitude:
            self.quad_q = tuple(int(model.jnt_qposadr[jid(f"quad{j}")]) for j in (1, 2))
            self.quad_v = tuple(int(model.jnt_dofadr[jid(f"quad{j}")]) for j in (1, 2))
        else:  # three consecutive slide joints x, y, z
            self.quad_q = tuple(int(model.jnt_qposadr[jid(f"quad{j}_x")]) for j in (1, 2))
            self.quad_v = tuple(int(model.jnt_dofadr[jid(f"quad{j}_x")]) for j in (1, 2))
            for j in (1, 2):
                for a, axis in enumerate("yz", start=1):
                    assert model.jnt_qposadr[jid(f"quad{j}_{axis}")] == self.quad_q[j - 1] + a
        self._quad_q = np.array(self.quad_q, dtype=np.int64)
        self._quad_v = np.array(self.quad_v, dtype=np.int64)

    def to_mujoco(self, X: np.ndarray, qpos: np.ndarray | None = None,
                  qvel: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``(qpos (nq,), qvel (nv,))`` of the full state ``X`` (48,); written into ``qpos``,
        ``qvel`` when given. ``q_r`` is normalised and ``R_j`` orthonormalised first (so a state
        slightly off the manifold, an RK4 stage or an estimate, still maps)."""
        X = np.ascontiguousarray(X, dtype=float)
        qpos = np.zeros(self.nq) if qpos is None else qpos
        qvel = np.zeros(self.nv) if qvel is None else qvel
        _to_mujoco(X, qpos, qvel, self._quad_q, self._quad_v, self.rod_q, self.rod_v,
                   self.attitude)
        return qpos, qvel

    def from_mujoco(self, qpos: np.ndarray, qvel: np.ndarray,
                    out: np.ndarray | None = None) -> np.ndarray:
        """Twinlift's full state (48,) of MuJoCo's ``qpos``, ``qvel`` (into ``out`` if given;
        the attitude block stays zero without the attitude layer)."""
        X = np.zeros(FULL_SIZE) if out is None else out
        _from_mujoco(np.asarray(qpos, dtype=float), np.asarray(qvel, dtype=float), X,
                     self._quad_q, self._quad_v, self.rod_q, self.rod_v, self.attitude)
        return X
