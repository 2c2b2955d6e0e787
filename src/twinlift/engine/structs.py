"""The records the engine passes around (named tuples: Numba unboxes each once per call).

``Model``, ``Options`` and ``Signals`` are what :func:`twinlift.engine.compile.compile_scenario`
makes of a scenario (the static model, the loop's options, the sampled signals — as MuJoCo's
``mjModel`` against ``mjData``); ``Sample`` is what a plant's ``evaluate`` returns for one
sample; ``Workspace`` is the scratch and memory of one run.
"""

from __future__ import annotations

from collections import namedtuple

#: Numba options of the plants' parts: inlined into the loop at the IR level, so a call passes
#: no arguments (the named tuples of arrays would otherwise be copied at every call, measured at
#: ~2x the time of the whole step) while each part keeps one definition
PART = {"cache": True, "nogil": True, "inline": "always"}
#: Numba options of the parts that run once per sample at most and only in some runs (the
#: vehicle, the desired-rate update): compiled out of line. Numba's IR inliner deep-copies a
#: callee block by block, each copy with the whole variable scope, so its cost grows with
#: blocks x variables and again with every level of nesting; inlining these into
#: ``full_commands`` (itself inlined three times per loop) made the cold compile of one full
#: plant loop 82 s instead of 45 s, for no run-time gain (measured: paper-full 20 s run, same time).
OUTLINED = {"cache": True, "nogil": True}

#: The static model of a run (read-only in the kernels): plant code (``MODEL_*``), attitude layer
#: on/off, tension-only cables (elastic plant only), plant and controller parameters (6,), gains
#: (8,), feed-forward mode, cable stiffness k (N/m) and damping c (N s/m), attitude settings
#: (ATT_SIZE,), the quadrotor inertia J_Q (3, 3) kg m^2, and the control law's own data ``ctrl``
#: (1-D, its layout is the law's; empty for the geometric controller), the vehicle options
#: ``vehicle`` (VEH_SIZE,) (``V_ON`` = 0: the ideal vehicle), and the control law's code
#: ``law`` (``LAW_*``; the baseline laws share one compiled loop and branch on it).
Model = namedtuple("Model", "plant attitude_on tension_only p_plant p_ctrl gains ff_mode "
                            "cable_k cable_c att J_Q ctrl vehicle law", defaults=(0,))
#: Options of the loop: integrator code (``INT_*``), step dt (s), number of steps, and the
#: thresholds of the guards (N, error-norm limit, m).
Options = namedtuple("Options", "method dt n_steps min_cable_force divergence_limit "
                                "min_separation")
#: Signals on the reference grid (sample k at row ``k * stride``): x_d, q̃_r with 4 derivatives
#: (m, 5, 3) and the disturbances (m, 4, 3); random channels drawn in the kernel per sample
#: (``random`` (4,) int64 flags, ``hold`` (4,) s, ``bound`` (4,), ``channel_seed`` (4,) int64,
#: ``sample_seed``); a single run draws its realisation on the grid instead (all flags 0).
Signals = namedtuple("Signals", "xd qd dist stride random hold bound channel_seed sample_seed")


#: What ``evaluate`` returns for one sample: the desired cable-force magnitudes |μ̃_j| (N), the
#: commanded thrust forces u_j (3-tuples, N), the tensions (N), and a plant problem (0, or the
#: event code of a singular thrust axis / heading, with the quadrotor and the quantity).
Sample = namedtuple("Sample", "n_1 n_2 u_1 u_2 T_1 T_2 problem index value")

#: Scratch and memory of one run (allocated once per run, kept across chunks): measured state
#: ``xm`` (24), cable lengths/rates ``cables`` (2, 2), desired attitudes ``R_d`` (2, 3, 3),
#: applied forces ``forces`` (2, 3) N and body moments ``moments`` (2, 3) N m, held thrusts
#: ``f_held`` (2,), desired rates ``rates`` (2, 2, 3), the two previous desired attitudes
#: ``history`` (2, 2, 3, 3) and their count ``n_history`` (1,), stage slopes ``slopes`` (4, n),
#: ``stage`` and ``X_next`` (n,), error norms ``err`` (8,), per-sample disturbance rows
#: ``dist_local`` (3, 4, 3), the given states ``given`` (m, n) a replay loads, and the current
#: attitudes ``R`` (2, 3, 3) copied out of the state (the loop keeps no array views); the
#: vehicle's memory (``twinlift.engine.vehicle``): issued commands of the last samples
#: ``act_queue`` (D, 2, CMD_SIZE) (a ring over the delay), ``act_state`` (3, 2, CMD_SIZE): the
#: latest issued command, the first one, the motor-lag state (its CMD_SATURATED slot: the flags
#: of the command applied); ``act_count`` (1,) int64: samples seen.
Workspace = namedtuple("Workspace", "xm cables R_d forces moments f_held rates history "
                                    "n_history slopes stage X_next err dist_local given R "
                                    "act_queue act_state act_count est R_meas")

#: A plant as the loop takes it (``twinlift.engine.plants``): a name (the suffix of its compiled
#: loop) and four compiled functions.
Plant = namedtuple("Plant", "name evaluate slope retract separation")
