"""The scripts in docs/examples/ are what users copy: each one runs, and each figure it prints is
checked against a value computed here another way (tests/_lqr_reference.py: finite differences,
scipy's Riccati solution, a brute-force optimal control solve, distances to the spheres)."""
import ast
import math
import re
import runpy
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from _lqr_reference import (dare, double_integrator_step, fd_jacobians, lqr_path_cost, optimal_cost,
                            polyline_points, zoh)

FOLDER = Path(__file__).resolve().parent.parent / "docs" / "examples"
EXAMPLES = sorted(p.stem for p in FOLDER.glob("*.py"))


@pytest.fixture
def run(capsys, tmp_path, monkeypatch):
    """Run one example: its module code, then its ``main()`` if it has one. Returns (module
    namespace, what main returned, printed text). Files the example writes go to tmp_path."""
    def go(name):
        monkeypatch.chdir(tmp_path)  # examples that write files write them here
        ns = runpy.run_path(str(FOLDER / f"{name}.py"), run_name="example")
        ret = ns["main"]() if "main" in ns else None
        out = capsys.readouterr().out
        assert out.strip(), f"{name} printed nothing"
        return ns, ret, out
    return go


def number(pattern: str, text: str) -> float:
    m = re.search(pattern, text)
    assert m, f"{pattern!r} not in the output:\n{text}"
    return float(m.group(1))


def test_every_example_is_checked_and_runs_as_a_script():
    assert set(EXAMPLES) == {name[len("test_"):] for name in globals() if name.startswith("test_")} - {
        "every_example_is_checked_and_runs_as_a_script"}
    for name in EXAMPLES:     # a main() is called by the script itself, as the reader runs it
        tree = ast.parse((FOLDER / f"{name}.py").read_text())
        if any(isinstance(n, ast.FunctionDef) and n.name == "main" for n in tree.body):
            guard = tree.body[-1]
            assert isinstance(guard, ast.If) and ast.unparse(guard) == "if __name__ == '__main__':\n    main()", name


def sphere_margin(points, center, radius) -> np.ndarray:
    """(p - c)'P(p - c) - 1 for a sphere: |p - c|^2 / r^2 - 1."""
    return np.sum((np.asarray(points) - center) ** 2, axis=-1) / radius**2 - 1.0


def reference_positions(reference, t) -> np.ndarray:
    return np.column_stack([np.interp(t, reference.t, reference.x[:, i]) for i in range(3)])


# ------------------------------------------------------------------------------------------ LQR
def test_lqr_about_hover(run):
    """V0 = 1/2 dx'S dx with S from scipy's DARE on finite-difference Jacobians of an RK4 step written
    here; the 10 s flight re-flown here with scipy's gain, clipped to the actuator limits."""
    ns, x_end, out = run("lqr_about_hover")
    robot = ns["ompl_lqr"].RobotModel.load("astrobee_arm")
    h, goal = 0.1, robot.hover_state(position=(1.0, 0.0, 0.0))

    def rk4(X, U):
        out = []
        for x, u in zip(X, U):
            k1 = robot.f(x, u)
            k2 = robot.f(x + 0.5 * h * k1, u)
            k3 = robot.f(x + 0.5 * h * k2, u)
            k4 = robot.f(x + h * k3, u)
            out.append(x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4))
        return np.array(out)

    # the Jacobians of the step map itself (the step is x -> rk4(x, u): differentiate it, not f)
    A, B = fd_jacobians(rk4, goal, np.zeros(robot.nu))
    S, K = dare(A, B, np.eye(robot.nx), 0.1 * np.eye(robot.nu))
    x = robot.hover_state()
    assert number(r"V0 = ([-\d.e+]+)", out) == pytest.approx(0.5 * (x - goal) @ S @ (x - goal), rel=1e-5)
    for _ in range(100):
        x = rk4([x], [np.clip(K @ (x - goal), robot.limits.lower, robot.limits.upper)])[0]
    printed = np.array([float(v) for v in re.search(r"position \[([^\]]*)\]", out).group(1).split()])
    np.testing.assert_allclose(printed, x[:3], atol=6e-4)
    assert number(r"error ([-\d.e+]+) m", out) == pytest.approx(np.linalg.norm(x[:3] - goal[:3]), rel=1e-2)
    np.testing.assert_allclose(x_end, x, atol=1e-6)


def test_ltv_lqr_double_integrator(run):
    """Both printed figures equal the least cost of any input sequence over the 50 steps, found by
    one least-squares solve on the double integrator written out (no Riccati recursion)."""
    _, (v0, simulated), out = run("ltv_lqr_double_integrator")
    A, B = double_integrator_step(2, 0.1)
    best, _, _ = optimal_cost(A, B, np.eye(4), 0.1 * np.eye(2), [1.0, -0.5, 0.0, 0.0], N=50, QN=10 * np.eye(4))
    assert number(r"V0 = ([-\d.]+)", out) == pytest.approx(best, abs=1e-6)
    assert number(r"simulated cost = ([-\d.]+)", out) == pytest.approx(best, abs=1e-6)
    assert v0 == pytest.approx(best, rel=1e-9) and simulated == pytest.approx(best, rel=1e-9)


# ------------------------------------------------------------------------------------------ MPC
def check_flight(log, reference, centres, radius, out_text, steps):
    """The printed statuses, rms position error and least keep-out margin recomputed from the flown
    states: errors against the reference interpolated here, margins against the spheres."""
    assert ast.literal_eval(re.search(r"statuses (\{[^}]*\})", out_text).group(1)) == dict(Counter(log.status))
    assert sum(Counter(log.status).values()) == log.steps == steps
    err = np.linalg.norm(log.x[:, :3] - reference_positions(reference, log.t), axis=1)
    assert number(r"rms error ([\d.]+) m", out_text) == pytest.approx(np.sqrt(np.mean(err**2)), abs=6e-5)
    margin = min(sphere_margin(log.x[:, :3], c, radius).min() for c in centres)
    assert number(r"min keep-out margin ([-+\d.]+)", out_text) == pytest.approx(margin, abs=6e-4)
    return margin


def test_ltv_mpc_timing(run):
    ns, _, out = run("ltv_mpc_timing")
    assert number(r"ltv-mpc, (\d+) steps", out) == 200
    margin = check_flight(ns["log"], ns["reference"], ns["centres"], 0.15, out, 200)
    # the reference cuts 3 cm into the first sphere; the MPC's flight keeps out of all five
    assert sphere_margin(ns["reference"].x[:, :3], ns["centres"][0], 0.15).min() < -0.3
    assert margin >= 0.0


def test_track_reference(run, tmp_path):
    ns, _, out = run("track_reference")
    centre = ns["mid"] + 0.12 * ns["normal"]
    lines = {line.split()[0]: line for line in out.splitlines() if line.strip()}
    follows = sphere_margin(ns["reference"].x[:, :3], centre, 0.15).min()
    margins = {name: check_flight(ns["logs"][name], ns["reference"], [centre], 0.15, lines[name], 100)
               for name in ("lqr", "ltv-mpc")}
    assert margins["lqr"] == pytest.approx(follows, abs=0.02)   # LQR follows the reference into the part
    assert margins["ltv-mpc"] >= 0.0                            # the MPC keeps out
    saved = np.load(tmp_path / "track_example" / "flown_log.npz")
    np.testing.assert_array_equal(saved["x"], ns["logs"]["ltv-mpc"].x)


# ------------------------------------------------------------------------------------------ planning
def test_plan_lqr_rrtstar(run):
    """Exact status; the printed cost is the edge-by-edge LQR cost-to-go with scipy's S for the
    example's double integrator (dt 0.1, Q = diag(1, 1, 0.5, 0.5), R = 0.5 I); path and flown
    trajectory clear of the ball (centre (1, 1), radius 0.4) at 1 mm."""
    _, (problem, result), out = run("plan_lqr_rrtstar")
    assert out.startswith("Exact solution") and result.exact
    S, _ = dare(*double_integrator_step(2, 0.1), np.diag([1.0, 1.0, 0.5, 0.5]), 0.5 * np.eye(2))
    cost = lqr_path_cost(result.states, lambda b: S)
    assert number(r"cost ([\d.]+)", out) == pytest.approx(cost, abs=6e-5)
    np.testing.assert_allclose(result.states[0], [0, 0, 0, 0])
    traj = result.trajectory
    assert number(r"trajectory: (\d+) samples", out) == len(traj)
    for X in (result.states, traj.x):
        assert math.dist(X[-1], [2, 2, 0, 0]) <= 0.05
        assert np.linalg.norm(polyline_points(X[:, :2]) - [1.0, 1.0], axis=1).min() >= 0.4


def test_plan_astrobee(run):
    """Exact status; the printed LQR cost recomputed edge by edge: the locked-arm base model
    linearised by finite differences at rest at the target's attitude rounded to the metric's grid,
    exact ZOH, scipy's DARE, with the problem's weights."""
    _, (problem, result), out = run("plan_astrobee")
    assert out.startswith("Exact solution") and result.exact
    sp = problem.space
    assert sp.metric == "attitude_grid" and sp.nx == 12
    grid, cache = sp.attitude_bin, {}

    def S_of(b):
        cell = tuple(np.round(b[3:6] / grid))
        if cell not in cache:
            op = np.r_[problem.start[:3], np.array(cell) * grid, np.zeros(6)]
            cache[cell] = dare(*zoh(*fd_jacobians(sp.dynamics.f_batch, op, np.zeros(6)), sp.dt), sp.Q, sp.R)[0]
        return cache[cell]

    assert number(r"LQR cost ([\d.]+)", out) == pytest.approx(lqr_path_cost(result.states, S_of), abs=6e-5)
    np.testing.assert_allclose(result.states[0], problem.start)
    assert math.dist(result.states[-1], problem.goal) <= problem.goal_region.getThreshold()
