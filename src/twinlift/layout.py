"""Flat-array layouts shared by every compiled kernel: the one place that names the slots.

Kernels take the dynamic state and the static model as flat ``float64`` arrays (the MuJoCo
mjModel/mjData split): a batch of scenarios is then just a 2-D array, and Numba sees plain
arrays. Python code never indexes these arrays by number; it uses the names below.

Reduced-model state (``docs/equations.md`` §3), shape ``(STATE_SIZE,)``::

    x_r (m) | v_r (m/s) | q_r (-) | omega_r (rad/s) | q_1 | omega_1 | q_2 | omega_2

``q_r`` points from rod endpoint 1 to endpoint 2; ``q_j`` from quadrotor j down to endpoint j.
"""

from __future__ import annotations

# --- reduced-model state: start index of each 3-vector -------------------------------------
X_R = 0
V_R = 3
Q_R = 6
W_R = 9
Q_1 = 12
W_1 = 15
Q_2 = 18
W_2 = 21
STATE_SIZE = 24

#: name -> start index, in storage order (the Result and the archive use these names)
STATE_FIELDS: dict[str, int] = {
    "x_r": X_R,
    "v_r": V_R,
    "q_r": Q_R,
    "omega_r": W_R,
    "q_1": Q_1,
    "omega_1": W_1,
    "q_2": Q_2,
    "omega_2": W_2,
}
#: unit vectors and the angular velocity that must stay tangent to each
SPHERE_PAIRS: tuple[tuple[int, int], ...] = ((Q_R, W_R), (Q_1, W_1), (Q_2, W_2))

# --- physical parameters (docs/equations.md §1), shape (PARAM_SIZE,) ----------------------------
P_M_Q = 0  # quadrotor mass, kg
P_M_R = 1  # rod mass, kg
P_L_R = 2  # rod HALF length, m
P_L_C = 3  # cable rest length, m
P_J_R = 4  # rod transverse inertia about its centre, kg m^2
P_G = 5  # gravitational acceleration, m/s^2
PARAM_SIZE = 6
PARAM_FIELDS: dict[str, int] = {"m_Q": P_M_Q, "m_r": P_M_R, "L_r": P_L_R, "L_c": P_L_C,
                                "J_r": P_J_R, "g": P_G}

# --- controller gains (docs/equations.md §4), shape (GAIN_SIZE,) --------------------------------
G_K_X = 0  # 1/s^2
G_K_V = 1  # 1/s
G_K_QR = 2  # 1/s^2
G_K_WR = 3  # 1/s
G_K_Q1 = 4  # 1/s^2
G_K_Q2 = 5
G_K_W1 = 6  # 1/s
G_K_W2 = 7
GAIN_SIZE = 8
GAIN_FIELDS: dict[str, int] = {"k_x": G_K_X, "k_v": G_K_V, "k_qr": G_K_QR, "k_wr": G_K_WR,
                               "k_q1": G_K_Q1, "k_q2": G_K_Q2, "k_w1": G_K_W1, "k_w2": G_K_W2}

# --- error norms recorded at every sample (DESIGN.md names), shape (ERROR_SIZE,) -----------
ERROR_NAMES: tuple[str, ...] = ("e_x", "e_v", "e_qr", "e_wr", "e_q1", "e_w1", "e_q2", "e_w2")
ERROR_SIZE = 8

# --- feed-forward modes of the cable loop (docs/equations.md §4, "Dropping the feed-forward") ---
FF_EXACT = 0  # exact omega_tilde_j and omega_tilde_j'
FF_NO_CABLE_ACCELERATION = 1  # omega_tilde_j' := 0
FF_NONE = 2  # omega_tilde_j := 0 and omega_tilde_j' := 0
FEEDFORWARD_MODES: dict[str, int] = {"exact": FF_EXACT,
                                     "no-cable-acceleration": FF_NO_CABLE_ACCELERATION,
                                     "none": FF_NONE}

# --- integrators -----------------------------------------------------------------------------
INT_EULER = 0  # explicit Euler, control held over the step (the paper's)
INT_RK4_ZOH = 1  # RK4 on the plant, control held over the step (digital controller)
INT_RK4 = 2  # RK4 on the closed loop, controller evaluated at every stage
INTEGRATORS: dict[str, int] = {"euler": INT_EULER, "rk4-zoh": INT_RK4_ZOH, "rk4": INT_RK4}
#: the control laws a scenario can select (``[controller] kind``); each has its compiled kernel
#: and its data in ``twinlift.engine.controllers``
CONTROLLER_KINDS: tuple[str, ...] = ("geometric", "decoupled", "lqr", "cooperative")
#: ``Model.law``: the code of each kind (its index in CONTROLLER_KINDS)
LAW_GEOMETRIC, LAW_DECOUPLED, LAW_LQR, LAW_COOPERATIVE = range(4)
LAW_CODES: dict[str, int] = {kind: code for code, kind in enumerate(CONTROLLER_KINDS)}
#: internal: the loop loads the next state from given samples (the adaptive path's replay)
INT_REPLAY = 3

# =============================================================================================
# Elastic (maximal-coordinate) model, docs/equations.md §2 — added for twinlift.models.elastic
# =============================================================================================
# State, shape (ELASTIC_STATE_SIZE,), in the order of the vectors' elastic_plant inputs::
#
#     x_Q1 (m) | v_Q1 (m/s) | x_Q2 | v_Q2 | x_r (m) | v_r (m/s) | q_r (-) | omega_r (rad/s)
#
# with |q_r| = 1 and omega_r ⊥ q_r. The physical parameters are the (PARAM_SIZE,) array above;
# the cable stiffness k (N/m) and damping c (N s/m) are passed to the kernels as two scalars.
E_X_Q1 = 0
E_V_Q1 = 3
E_X_Q2 = 6
E_V_Q2 = 9
E_X_R = 12
E_V_R = 15
E_Q_R = 18
E_W_R = 21
ELASTIC_STATE_SIZE = 24
ELASTIC_STATE_FIELDS: dict[str, int] = {
    "x_Q1": E_X_Q1,
    "v_Q1": E_V_Q1,
    "x_Q2": E_X_Q2,
    "v_Q2": E_V_Q2,
    "x_r": E_X_R,
    "v_r": E_V_R,
    "q_r": E_Q_R,
    "omega_r": E_W_R,
}

# =============================================================================================
# Full closed-loop state (models with the attitude layer or elastic cables), shape (FULL_SIZE,)
# =============================================================================================
# plant state (24: the reduced layout above, or the elastic layout) | R_1 (9, row-major) |
# Omega_1 (3, body, rad/s) | R_2 (9) | Omega_2 (3). Without the attitude layer the last 24
# slots are unused.
F_PLANT = 0
F_R_1 = 24
F_OMEGA_1 = 33
F_R_2 = 36
F_OMEGA_2 = 45
FULL_SIZE = 48

MODEL_REDUCED = 0
MODEL_ELASTIC = 1
MODELS: dict[str, int] = {"reduced": MODEL_REDUCED, "elastic": MODEL_ELASTIC}

# attitude-layer options, shape (ATT_SIZE,)
A_K_R = 0  # N m
A_K_OMEGA = 1  # N m s
A_EPS_R = 2  # attitude time scale, -
A_B1D = 3  # heading b1d (3 slots)
A_MIN_THRUST = 6  # N; |u_j| below this: thrust axis undefined (fatal event)
A_RATES_BACKWARD = 7  # 1.0: Ω_d, Ω̇_d by backward differences; 0.0: zero
ATT_SIZE = 8

# vehicle options (``[vehicle]``, docs/vehicle.md), shape (VEH_SIZE,); V_ON = 0.0: ideal vehicle
V_ON = 0  # 1.0: the actuator path below runs (commands held over each step)
V_F_MIN = 1  # N; thrust magnitude lower limit
V_F_MAX = 2  # N; thrust magnitude upper limit (inf: none)
V_TILT_COS = 3  # cos of the largest tilt of the commanded thrust from e3 (-1: none)
V_TILT_SIN = 4  # its sin
V_M_MAX = 5  # N m; body-moment limit per axis (3 slots, inf: none)
V_ALPHA = 8  # exp(-dt/tau): one step of the first-order motor lag (0: no lag)
V_RATE_STEPS = 9  # plant steps per control update (1: every step)
V_DELAY_STEPS = 10  # plant steps between a command's computation and its effect
V_LAG_MEAN = 11  # (tau/dt)(1 - exp(-dt/tau)): the lag's mean over a step (0: no lag)
# sensors (``[sensors]``, docs/vehicle.md): what the controller measures at its control instants
V_SENSE_ON = 12  # 1.0: the measurement below replaces the exact state in the control law
V_NOISE = 13  # white-noise std per channel kind (SENSOR_CHANNELS order, 8 slots; SI, rad)
V_BIAS = 21  # std of the constant bias drawn once per run, per channel (8 slots)
V_SENSE_SEED = 29  # the seed of the measurement streams (an integer < 2**53)
# estimator (``[estimator]``, docs/vehicle.md): between the measurement and the control law
V_EST_ON = 30  # 1.0: a steady-state Kalman filter on the measurement (engine/estimator.py)
V_EST_H = 31  # s; the filter's step: the control period
V_EST_GAIN = 32  # 12 slots: (k_pp, k_pr, k_rp, k_rr) per group of EST_GROUPS
# rotors (``[vehicle.rotors]``, docs/vehicle.md): allocation of (f_j, M_j) to four rotors
V_ROTOR_ON = 44  # 1.0: commands are allocated to rotor speeds and saturated per rotor
V_ROTOR_S_MIN = 45  # (rad/s)^2; the smallest squared rotor speed
V_ROTOR_S_MAX = 46  # (rad/s)^2; the largest squared rotor speed
V_ROTOR_MIX = 47  # 16 slots, row-major: (f, M_x, M_y, M_z) = MIX @ (omega_i^2)
V_ROTOR_ALLOC = 63  # 16 slots, row-major: its inverse, omega_i^2 = ALLOC @ (f, M)
V_ROTOR_ATTITUDE_FIRST = 79  # 1.0: roll and pitch before the thrust when saturated; 0.0: thrust
VEH_SIZE = 80
#: the estimator's groups: (position-like, rate-like) pairs, each with its own gains
EST_GROUPS = ("rod_centre", "rod_direction", "cable_direction")
#: the measured channel kinds, in V_NOISE / V_BIAS order (cables 1 and 2 and quadrotors 1 and 2
#: each draw their own); the last two are read by the attitude layer only
SENSOR_CHANNELS = ("position", "velocity", "rod_direction", "rod_rate", "cable_direction",
                   "cable_rate", "attitude", "body_rate")

# one command of the actuator path, per quadrotor, shape (CMD_SIZE,)
CMD_U = 0  # the commanded thrust vector after the tilt limit, N (3 slots)
CMD_F = 3  # the thrust magnitude after the limits, N
CMD_AUX = 4  # point-mass: unit thrust direction; attitude layer: body moment M_j, N m (3)
CMD_SATURATED = 7  # limits active: 1 thrust magnitude, 2 tilt, 4 moment, 8 rotor (bit flags)
CMD_SIZE = 8
#: the vehicle's limits by bit of CMD_SATURATED (bit i: 2**i)
LIMIT_NAMES = ("thrust", "tilt", "moment", "rotor")
