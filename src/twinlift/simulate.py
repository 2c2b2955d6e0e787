"""One closed-loop run: :func:`simulate`, the public entry point.

:func:`simulate` applies the keyword overrides, checks the step against the stability estimate,
compiles the scenario (:func:`twinlift.engine.compile.compile_scenario`: the initial state
projected onto the manifold, warning by how much, E28; the reference and disturbances sampled on
the time grid) and runs it through the one loop (:func:`twinlift.engine.series.run_series`), or
through SciPy for ``radau``/``lsoda`` (:mod:`twinlift.stiff`). Failures are data: a fatal event
stops the run at that sample, everything before it is kept, and ``Result.status`` says
``"stopped"``.
"""

from __future__ import annotations

import dataclasses

from twinlift.engine.compile import compile_scenario, project_initial_state
from twinlift.engine.series import run_series
from twinlift.errors import ScenarioError
from twinlift.result import Result
from twinlift.scenario import Scenario

__all__ = ["simulate", "project_initial_state", "OVERRIDES", "ENGINES"]

#: the plants simulate() can fly the controller on (``engine=``; ``docs/mujoco.md``)
ENGINES = ("native", "mujoco")


#: keyword overrides of simulate() -> dotted scenario path
OVERRIDES = {
    "integrator": "solver.integrator",
    "dt": "solver.dt",
    "duration": "solver.duration",
    "divergence_limit": "solver.divergence_limit",
    "feedforward": "controller.feedforward",
}


def simulate(scenario: Scenario, *, integrator: str | None = None, dt: float | None = None,
             duration: float | None = None, divergence_limit: float | None = None,
             feedforward: str | None = None, progress: bool | None = None,
             raise_on_failure: bool = False, engine: str = "native") -> Result:
    """Simulate the closed loop of a scenario; keyword options override the scenario's own.

    Parameters
    ----------
    scenario : Scenario
    integrator : {"euler", "rk4-zoh", "rk4"}, optional
    dt, duration : float, optional
        Step and horizon (s).
    divergence_limit : float, optional
        The run stops when any error norm exceeds it.
    feedforward : {"exact", "no-cable-acceleration", "none"}, optional
    progress : bool, optional
        Show a tqdm progress bar; by default only for runs expected to last over ~2 s.
    raise_on_failure : bool
        Raise ``RuntimeError`` (with the event message) instead of returning a stopped Result.
    engine : {"native", "mujoco"}
        ``"mujoco"`` flies the same controller on MuJoCo's model of the plant
        (``docs/mujoco.md``: elastic cables, ``rk4-zoh`` or ``rk4``; needs
        ``pip install 'twinlift[mujoco]'``).

    Returns
    -------
    Result
        Time series, events and status: ``"completed"``; ``"stopped"`` when a fatal event ended
        the run (the samples before it are kept); ``"interrupted"`` after Ctrl-C (the samples
        computed so far are kept).
    """
    if not isinstance(scenario, Scenario):
        raise ScenarioError(
            f"scenario: expected a twinlift.Scenario, got {type(scenario).__name__}")
    if engine not in ENGINES:
        raise ScenarioError(f"engine = {engine!r}: unknown engine; allowed: "
                            f"{', '.join(map(repr, ENGINES))}", field="engine")
    given = {"integrator": integrator, "dt": dt, "duration": duration,
             "divergence_limit": divergence_limit, "feedforward": feedforward}
    changes = {OVERRIDES[k]: v for k, v in given.items() if v is not None}
    sc = scenario.replace(changes) if changes else scenario
    from twinlift.engine.notice import end
    from twinlift.feasibility import warn_if_infeasible
    from twinlift.stability import check_step

    if engine != "mujoco":  # a cold loop says so now, before the smaller compiles on its way
        from twinlift.engine.series import announce_loop

        announce_loop(sc, progress)
    try:
        step_hint = check_step(sc)  # warns (StepSizeWarning) when dt exceeds the estimate
        warn_if_infeasible(sc)  # warns (InfeasibleSetupWarning) when the vehicle cannot hover
        if engine == "mujoco":
            from twinlift.mujoco.engine import simulate_mujoco

            result = simulate_mujoco(sc, progress)
        elif sc.solver.adaptive:
            from twinlift.engine.adaptive import simulate_stiff

            result = simulate_stiff(sc, compile_scenario(sc), progress)
        else:
            result = run_series(sc, compile_scenario(sc), progress)
    finally:
        end()  # an early announcement whose compile did not come (a refused run, an error)
    if step_hint is not None:
        result = _with_hint(result, step_hint)
    if raise_on_failure and not result.ok:
        raise RuntimeError(result.failure_message() or f"run {result.status}")
    return result


def _with_hint(result: Result, hint: str) -> Result:
    """``result`` with ``hint`` appended to the message of each fatal event."""
    if not any(e.fatal for e in result.events):
        return result
    events = tuple(dataclasses.replace(e, message=f"{e.message} {hint}") if e.fatal else e
                   for e in result.events)
    return dataclasses.replace(result, events=events, _cache={})
