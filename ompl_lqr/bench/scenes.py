"""The benchmark's scenes and how a planner sees them.

Scenes (``BENCH_SCENES``): ``printer_to_site`` (the paper's leg), ``moving_start`` (flying at
0.18 m/s straight at a part), ``crossing`` (a part crosses the route), ``drifting_part`` (a
released part drifts across the route) and ``narrow_passage``, all shipped in ``data/scenes``.

Views (:data:`VIEWS`) of a scene with moving keep-outs, each a separate named variant:

* ``motion`` (default): the scene as it is. LQR-RRT* plans among the moving keep-outs at their
  times; OMPL's stock planners cannot (their checks have no clock: they see the keep-outs where
  they are at the start time, the "ignores motion" case).
* ``frozen``: the keep-outs frozen where they are at t = 0, for every planner (what a
  time-unaware planner assumes), explicitly.
* ``swept``: every moving ellipsoid replaced by static copies along its path over its schedule
  (:func:`swept_keepouts`: a conservative time-unaware representation, "plans around the sweep").

Whatever the view, the flown trajectory is checked against the TRUE moving keep-outs at its own
times (:func:`flown_clearance`).
"""
from __future__ import annotations

import logging
import math

import numpy as np

from ..errors import InputError
from ..scene.clearance import is_moving, polyline_clearance
from ..scene.ellipsoid import EllipsoidSet
from ..scene.keepouts import KeepOuts

BENCH_SCENES = ("printer_to_site", "moving_start", "crossing", "drifting_part", "narrow_passage")
VIEWS = ("motion", "frozen", "swept")
DEFAULT_VIEWS = ("motion", "swept")

log = logging.getLogger(__name__)


def load_scene(spec):
    """A scene by shipped name, YAML path, or ``family:seed`` (an unseen member of a scene family,
    :func:`ompl_lqr.scene.families.make_scene`)."""
    from pathlib import Path

    from ..scene.families import make_scene
    from ..scene.scene import Scene

    spec = str(spec)
    if ":" in spec and not Path(spec).is_file():
        family, _, seed = spec.partition(":")
        try:
            seed = int(seed)
        except ValueError:
            raise InputError("scene", spec, "family scenes are written family:seed with an integer seed") from None
        return make_scene(family, seed)
    return Scene.load(spec)


# ---------------------------------------------------------------------------- static views
def frozen_ellipsoids(ells: EllipsoidSet, t: float = 0.0) -> EllipsoidSet:
    """The ellipsoids where they are at time ``t``, without motion."""
    return EllipsoidSet(ells.centers_at(t)[0], ells.P, ells.names, ())


def swept_ellipsoids(ells: EllipsoidSet, horizon: float | None = None, spacing: float | None = None) -> EllipsoidSet:
    """Static cover of every moving ellipsoid's sweep over [0, ``horizon``] (default: the end of
    its schedule): copies at times whose centres are <= ``spacing`` apart (default half the
    smallest semi-axis), each grown by spacing / 2, so the ellipsoid anywhere between two copies lies
    inside one of them (a centre within spacing / 2 of a copy's; growth by a ball is conservative:
    ``EllipsoidSet.inflated``)."""
    if not ells.has_motion:
        return ells
    spacing = 0.5 * ells.smallest_semi_axis() if spacing is None else float(spacing)
    out = EllipsoidSet.empty()
    for i, motion in enumerate(ells.motions):
        one = EllipsoidSet(ells.centers[i:i + 1], ells.P[i:i + 1], (ells.names[i],), (motion,))
        if motion is None:
            out = out.union(one)
            continue
        end = motion.end_time if horizon is None else float(horizon)
        if not (math.isfinite(end) and end >= 0):
            raise InputError("horizon", horizon, "a swept keep-out needs a finite, non-negative horizon")
        fine = np.linspace(0.0, end, 2001)
        path = one.centers_at(fine, fine.size)[:, 0]
        arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))]
        n = max(2, int(math.ceil(arc[-1] / spacing)) + 1)
        times = np.interp(np.linspace(0.0, arc[-1], n), arc, fine)
        centres = one.centers_at(times, n)[:, 0]
        copies = EllipsoidSet(centres, np.repeat(one.P, n, axis=0), tuple(f"{ells.names[i]}@{t:.2f}s" for t in times), ())
        out = out.union(copies.inflated(0.5 * spacing))
    return out


def static_keepouts(keepouts: KeepOuts, view: str, horizon: float | None = None) -> KeepOuts:
    """``keepouts`` without motion: frozen at t = 0 (views ``frozen``, and ``motion`` for a
    time-unaware problem) or swept (view ``swept``)."""
    if view not in VIEWS:
        raise InputError("view", view, f"must be one of {VIEWS}")
    ells = keepouts.ellipsoids
    static = swept_ellipsoids(ells, horizon) if view == "swept" else frozen_ellipsoids(ells)
    return KeepOuts(keepouts.physical, static, keepouts.meshes, keepouts.inflation)


def scene_view(scene, keepouts: KeepOuts):
    """A copy of ``scene`` whose keep-outs are ``keepouts`` (start, goal, bounds unchanged)."""
    view = scene.model_copy()
    view._keepouts = keepouts
    return view


# ---------------------------------------------------------------------------- problems
def planning_problem(scene, view: str = "motion", **kwargs):
    """The PlanningProblem a planner gets for ``scene`` seen as ``view`` (module doc)."""
    from ..planning.problem import PlanningProblem

    if view not in VIEWS:
        raise InputError("view", view, f"must be one of {VIEWS}")
    if view == "motion" or not is_moving(scene.keepouts):
        return PlanningProblem.from_scene(scene, **kwargs)
    return PlanningProblem.from_scene(scene_view(scene, static_keepouts(scene.keepouts, view)), **kwargs)


def views_of(scene, views) -> list[str]:
    """The views that differ for ``scene`` (only ``motion`` when nothing moves) and can be posed:
    a view whose static keep-outs cover the start or the goal (the drifting part's sweep covers
    the goal it drifts over) is skipped with a warning naming the reason: no time-unaware planner
    can solve it, and the bench goes on with the other views."""
    if not is_moving(scene.keepouts):
        return ["motion"]
    kept = []
    for view in views:
        reason = unposable(scene, view)
        if reason:
            log.warning("%s: view %s skipped: %s", getattr(scene, "name", "scene"), view, reason)
        else:
            kept.append(view)
    return kept


def unposable(scene, view: str) -> str:
    """Why ``scene`` seen as ``view`` is no planning problem ('' when it is one)."""
    if view == "motion":
        return ""
    try:
        planning_problem(scene, view)
    except InputError as exc:
        if exc.field in ("start", "goal"):
            return f"its {exc.field} lies inside the view's static keep-outs ({exc.reason})"
        raise
    return ""


def flown_clearance(trajectory, keepouts) -> float:
    """The smallest base clearance [m] of a flown trajectory against the true (moving) keep-outs at
    the trajectory's own times (negative: it collides)."""
    return float(polyline_clearance(trajectory.x[:, :3], keepouts, trajectory.t).minimum)
