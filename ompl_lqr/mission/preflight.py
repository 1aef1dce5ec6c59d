"""The per-leg settings of a scenario, checked when it is loaded, before any leg flies: the planner
(a known configuration, its parameters against its table or OMPL's declarations, the planning
problem's options) and the controller's name. A typo then costs a one-line error (exit 2) at once,
not a failed mission after the first legs (it used to surface at the first leg, exit 1).

Not checked here: the controller's ``options``, which only its constructor knows; a wrong one is
reported when the controller is first built (at the first leg).
"""
from __future__ import annotations

import math
import numbers

from ..errors import InputError, SceneError
from .events import check_events

PLANNER_OPTIONS = ("problem", "params")
PROBLEM_OPTIONS = ("goal_tolerance", "goal_metric")   # PlanningProblem.from_scene's, besides the space settings
GOAL_METRICS = ("euclidean", "lqr")


def check_scenario(scenario, source: str) -> None:
    """SceneError naming the dotted field when a leg's planner or controller setting cannot work."""
    try:
        check_planner(scenario.planner)
        check_controller(scenario.controller.name)
        check_events(scenario.events, len(scenario.targets()))
    except InputError as exc:
        raise SceneError(exc.field, exc.value, f"{exc.reason} (in {source})") from None


def check_planner(settings) -> None:
    from ..planning import ompl_params, parameters, registry

    try:
        cfg = registry.load_config(settings.name)
    except InputError as exc:
        raise InputError("planner.name", settings.name, exc.reason) from None
    options = settings.options
    unknown = sorted(set(options) - set(PLANNER_OPTIONS))
    if unknown:
        raise InputError(f"planner.options.{unknown[0]}", options[unknown[0]],
                         f"unknown option; allowed: {', '.join(PLANNER_OPTIONS)}")
    for key in PLANNER_OPTIONS:
        if not isinstance(options.get(key, {}), dict):
            raise InputError(f"planner.options.{key}", options[key], "must be a mapping")
    params, problem = options.get("params", {}), options.get("problem", {})
    if cfg.is_ours:
        _prefixed("planner.options.params", lambda: _check_ours(parameters, params))
    else:
        ompl_params.check(cfg.planner[3:], params, "planner.options.params", module=cfg.planner[:2])
    space = {k: v for k, v in problem.items() if k not in PROBLEM_OPTIONS}
    _prefixed("planner.options.problem",
              lambda: parameters.check("space", space, "an LQRSpace setting or a problem option "
                                                       f"({', '.join(PROBLEM_OPTIONS)})"))
    if "goal_metric" in problem and problem["goal_metric"] not in GOAL_METRICS:
        raise InputError("planner.options.problem.goal_metric", problem["goal_metric"],
                         f"must be one of {', '.join(GOAL_METRICS)}")
    tol = problem.get("goal_tolerance", 1.0)
    if isinstance(tol, bool) or not isinstance(tol, numbers.Real) or not (math.isfinite(tol) and tol > 0):
        raise InputError("planner.options.problem.goal_tolerance", tol, "must be a finite number > 0 [m]")


def check_controller(name: str) -> None:
    from ..control import available_controllers

    if name not in available_controllers():
        raise InputError("controller.name", name,
                         f"unknown controller; available: {', '.join(available_controllers())}")


def _check_ours(parameters, params: dict) -> None:
    planner, space = parameters.split(params)
    parameters.check("planner", planner, "an LQR-RRT* parameter")
    parameters.check("space", space, "an LQRSpace setting")


def _prefixed(prefix: str, check) -> None:
    try:
        check()
    except InputError as exc:
        raise InputError(f"{prefix}.{exc.field}", exc.value, exc.reason) from None
