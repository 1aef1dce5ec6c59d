"""Scene families: seeded generators of planning scenes of one kind, for benchmarks on scenes nobody
tuned on.

    doc = generate("gates", seed=7)        # a scene document (the YAML schema of docs/scenes.md)
    scene = make_scene("window_walls", 3)  # validated Scene (start and goal free, inside the bounds)

Families (every length in metres, the robot a 0.25 m ball about its base centre):

* ``window_walls``: 1-3 thin walls across the workspace, each with one square window at a random
  height and side, 0.05-0.15 m wider than the robot on each side (the shipped ``narrow_passage``
  is one of these with a centred window).
* ``gates``: a slalom of 3-4 ellipsoidal gates 1.4-1.8 m apart: each gate is one flat ellipsoid
  covering the workspace's cross-section but for a gap of 0.35-0.5 m (for the base centre, at the
  gate plane) on alternating sides (+y, -y, ...).
* ``clutter``: 20-40 random ellipsoids (semi-axes 0.1-0.35 m, random orientation) between start
  and goal, none within 0.6 m of either (the shipped ``cluttered`` is one of these).
* ``bent_tunnel``: an L-shaped tunnel in a slab of boxes: along +x, then along +y; the base centre
  has 0.08-0.15 m of play each way.
* ``crossing`` (moving): a part (radius 0.15-0.3 m) crosses the route from start to a goal
  2.5-3.2 m away at 0.08-0.14 m/s from either side, timed to be on the route, 35-65 % of the way,
  when a robot cruising at 0.15 m/s would be there (the kind of the shipped ``crossing``).
* ``drifting`` (moving): a structure of 3-6 placed parts short of the goal, and a released part
  drifting across the goal at 0.05-0.09 m/s, over it 12-25 s after the start: a robot that arrives
  first and holds there is hit (the kind of the shipped ``drifting_part``).

The generator is deterministic in ``seed`` (numpy ``default_rng(seed)``); a draw whose start or goal
lands in a keep-out is redrawn from the same stream, so every seed gives a valid scene.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from ..errors import InputError, SceneError

RADIUS = 0.25
_ROUND = 4


def _doc(name: str, low, high, start, goal, *, ellipsoids=(), meshes=(), description: str = "") -> dict:
    return {"name": name, "description": description, "robot": "astrobee_arm",
            "bounds": {"position": {"low": [float(v) for v in low], "high": [float(v) for v in high]},
                       "velocity": 0.2, "attitude_rate": 0.1745},
            "start": {"position": [round(float(v), _ROUND) for v in start]},
            "goal": {"position": [round(float(v), _ROUND) for v in goal], "tolerance": 0.05},
            "robot_radius": RADIUS, "obstacles": {"ellipsoids": list(ellipsoids), "meshes": list(meshes)}}


def _box(name: str, size, center) -> dict:
    return {"name": name, "box": [round(float(v), _ROUND) for v in size],
            "center": [round(float(v), _ROUND) for v in center]}


def _wall_with_window(prefix: str, x: float, thickness: float, low, high, wy: float, wz: float,
                      half: float) -> list[dict]:
    """Four slabs at ``x`` covering the (y, z) cross-section ``low..high`` (grown 0.5 m past it)
    except a square window of half-width ``half`` centred at (wy, wz)."""
    y0, y1, z0, z1 = low[1] - 0.5, high[1] + 0.5, low[2] - 0.5, high[2] + 0.5
    slabs = [("top", (y0, y1), (wz + half, z1)), ("bottom", (y0, y1), (z0, wz - half)),
             ("left", (y0, wy - half), (wz - half, wz + half)), ("right", (wy + half, y1), (wz - half, wz + half))]
    return [_box(f"{prefix}_{side}", (thickness, ys[1] - ys[0], zs[1] - zs[0]),
                 (x, 0.5 * (ys[0] + ys[1]), 0.5 * (zs[0] + zs[1]))) for side, ys, zs in slabs]


def window_walls(rng: np.random.Generator, name: str) -> dict:
    low, high = np.array([-1.0, -1.5, -1.5]), np.array([1.0 + 1.5 * 3, 1.5, 1.5])
    n = int(rng.integers(1, 4))
    xs = 1.5 + 1.5 * np.arange(n)
    meshes = []
    for i, x in enumerate(xs):
        half = RADIUS + float(rng.uniform(0.05, 0.15))
        wy, wz = (float(v) for v in rng.uniform(-0.9, 0.9, 2))
        meshes += _wall_with_window(f"wall{i}", float(x), 0.1, low, high, wy, wz, half)
    start = (0.0, *rng.uniform(-1.0, 1.0, 2))
    goal = (float(xs[-1]) + 1.2, *rng.uniform(-1.0, 1.0, 2))
    high[0] = goal[0] + 0.8
    return _doc(name, low, high, start, goal, meshes=meshes,
                description=f"{n} wall(s) with one window each, 0.05-0.15 m of play")


def gates(rng: np.random.Generator, name: str) -> dict:
    n = int(rng.integers(3, 5))
    spacing = float(rng.uniform(1.4, 1.8))
    low, high = np.array([-1.0, -1.5, -1.0]), np.array([1.0 + spacing * n, 1.5, 1.0])
    ellipsoids = []
    side = 1.0 if rng.random() < 0.5 else -1.0
    for i in range(n):
        gap = float(rng.uniform(0.35, 0.5))         # free width for the base centre at the gate plane
        edge = side * (1.5 - gap)                   # where the inflated gate ends
        far = -side * 3.0                           # beyond the opposite bound
        # the physical ellipsoid ends RADIUS short of ``edge``: inflated by the robot ball it reaches it
        ellipsoids.append({"name": f"gate{i}", "center": [round(0.5 * spacing + spacing * i, _ROUND),
                                                          round(0.5 * (edge + far) - side * 0.5 * RADIUS, _ROUND), 0.0],
                           "semi_axes": [0.08, round(0.5 * abs(edge - far) - 0.5 * RADIUS, _ROUND), 2.0]})
        side = -side
    start = (-0.5, float(rng.uniform(-0.5, 0.5)), 0.0)
    goal = (spacing * n + 0.5, float(rng.uniform(-0.5, 0.5)), 0.0)
    return _doc(name, low, high, start, goal, ellipsoids=ellipsoids,
                description=f"slalom through {n} alternating ellipsoidal gates")


def clutter(rng: np.random.Generator, name: str) -> dict:
    low, high = np.array([-1.0, -1.0, -1.0]), np.array([4.0, 4.0, 4.0])
    start, goal = np.array([-0.5, -0.5, -0.5]), np.array([3.5, 3.5, 3.5])
    ellipsoids = []
    while len(ellipsoids) < int(rng.integers(20, 41)):
        c = rng.uniform(0.0, 3.0, 3)
        if min(np.linalg.norm(c - start), np.linalg.norm(c - goal)) < 1.0:
            continue
        ellipsoids.append({"name": f"rock_{len(ellipsoids):02d}", "center": [round(float(v), _ROUND) for v in c],
                           "semi_axes": [round(float(v), _ROUND) for v in rng.uniform(0.1, 0.35, 3)],
                           "rpy": [round(float(v), _ROUND) for v in rng.uniform(-np.pi, np.pi, 3)]})
    return _doc(name, low, high, start, goal, ellipsoids=ellipsoids, description="random ellipsoid clutter")


def bent_tunnel(rng: np.random.Generator, name: str) -> dict:
    play = float(rng.uniform(0.08, 0.15))
    w = RADIUS + play                    # wall surface to corridor centre line
    lx, ly = (float(v) for v in rng.uniform(2.0, 3.5, 2))
    # corridor centre lines: y = 0 for x in [x0, lx], then x = lx for y in [0, y1]; z is held by the bounds
    x0, x1, y0, y1 = -0.5, lx + w + 0.5, -w - 0.5, ly + 0.5
    low, high = np.array([x0, y0, -0.1]), np.array([x1, y1, 0.1])

    def block(label, xs, ys):
        return _box(label, (xs[1] - xs[0], ys[1] - ys[0], 2.0), (0.5 * (xs[0] + xs[1]), 0.5 * (ys[0] + ys[1]), 0.0))

    meshes = [block("south", (x0 - 1, x1 + 1), (y0 - 1, -w)),       # below the x leg and the corner
              block("east", (lx + w, x1 + 1), (-w, y1 + 1)),         # right of the y leg
              block("inner", (x0 - 1, lx - w), (w, y1 + 1))]         # inside the bend
    return _doc(name, low, high, (0.0, 0.0, 0.0), (lx, ly, 0.0), meshes=meshes,
                description=f"L-shaped tunnel {lx:.1f} m then {ly:.1f} m, {play:.2f} m of play each way")


def _mover(name: str, center, radius: float, velocity, duration: float) -> dict:
    """A spherical keep-out moving at constant ``velocity`` for ``duration`` seconds from ``center``."""
    return {"name": name, "center": [round(float(v), _ROUND) for v in center], "semi_axes": [round(radius, _ROUND)] * 3,
            "motion": {"times": [0.0, round(duration, _ROUND)],
                       "offsets": [[0.0, 0.0, 0.0], [round(float(v) * duration, _ROUND) for v in velocity]]}}


def crossing(rng: np.random.Generator, name: str) -> dict:
    low, high = np.array([-1.0, -2.0, -1.0]), np.array([4.0, 2.0, 1.0])
    start = np.zeros(3)
    goal = np.array([rng.uniform(2.5, 3.2), rng.uniform(-0.5, 0.5), rng.uniform(-0.3, 0.3)])
    radius, speed = float(rng.uniform(0.15, 0.3)), float(rng.uniform(0.08, 0.14))
    side = 1.0 if rng.random() < 0.5 else -1.0              # the part comes from +y or -y
    on_route = start + rng.uniform(0.35, 0.65) * (goal - start)
    t_meet = float(np.linalg.norm(on_route - start)) / 0.15
    velocity = np.array([0.0, -side * speed, 0.0])
    travel = t_meet + 1.5 / speed                             # on to 1.5 m past the route
    crosser = _mover("crosser", on_route - velocity * t_meet, radius, velocity, travel)
    return _doc(name, low, high, start, goal, ellipsoids=[crosser],
                description=f"a {radius:.2f} m part crossing the route at {speed:.3f} m/s, on it at t = {t_meet:.1f} s")


def drifting(rng: np.random.Generator, name: str) -> dict:
    low, high = np.array([-1.0, -2.0, -1.0]), np.array([4.0, 2.0, 2.0])
    start = np.array([0.0, 0.0, 0.0])
    goal = np.array([rng.uniform(2.6, 3.2), rng.uniform(-0.3, 0.3), rng.uniform(0.0, 0.3)])
    parts = [{"name": f"part_{i}", "center": [round(float(v), _ROUND) for v in
                                              (goal[0] - rng.uniform(0.7, 1.3), rng.uniform(-0.4, 0.4), rng.uniform(-0.2, 0.4))],
              "semi_axes": [0.12, 0.12, 0.09]} for i in range(int(rng.integers(3, 7)))]
    speed, t_over = float(rng.uniform(0.05, 0.09)), float(rng.uniform(12.0, 25.0))
    side = 1.0 if rng.random() < 0.5 else -1.0
    velocity = np.array([0.0, -side * speed, 0.0])
    drifter = _mover("drifter", goal - velocity * t_over, 0.12, velocity, t_over + 1.5 / speed)
    return _doc(name, low, high, start, goal, ellipsoids=parts + [drifter],
                description=f"a part drifting across the goal at {speed:.3f} m/s, over it at t = {t_over:.1f} s")


FAMILIES: dict[str, Callable[[np.random.Generator, str], dict]] = {
    "window_walls": window_walls, "gates": gates, "clutter": clutter, "bent_tunnel": bent_tunnel,
    "crossing": crossing, "drifting": drifting}


def generate(family: str, seed: int) -> dict:
    """The scene document of ``family`` for ``seed`` (module doc); redrawn until start and goal are free."""
    if family not in FAMILIES:
        raise InputError("family", family, f"unknown scene family; known: {', '.join(sorted(FAMILIES))}")
    return _valid(family, int(seed))[0]


def make_scene(family: str, seed: int):
    """The validated :class:`~ompl_lqr.scene.Scene` of ``family`` for ``seed``."""
    if family not in FAMILIES:
        raise InputError("family", family, f"unknown scene family; known: {', '.join(sorted(FAMILIES))}")
    return _valid(family, int(seed))[1]


def _valid(family: str, seed: int):
    from .scene import Scene

    rng = np.random.default_rng(seed)
    name = f"{family}_{seed}"
    for _ in range(100):
        doc = FAMILIES[family](rng, name)
        try:
            return doc, Scene.from_dict(doc, source=name)
        except SceneError:
            continue
    raise SceneError("family", family, f"no valid draw in 100 tries for seed {seed}")
