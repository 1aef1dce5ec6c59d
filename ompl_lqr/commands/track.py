"""Fly a timed trajectory on the simulated robot with a tracking controller (LQR, LTV-MPC, NMPC);
write the flown trajectory, the per-step log, a JSON summary and a Fig. 7-style plot."""
from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..output_dir import check_output_dir
from ..trajectory import UNTIMED, Trajectory
from . import argtypes

log = logging.getLogger(__name__)
MAX_STEPS = 1_000_000   # controller steps of one flight (a day at dt = 0.1 s): bounds the time and the logs' memory


def add_arguments(parser) -> None:
    parser.add_argument("--trajectory", required=True, type=Path, help="timed reference (.npz Trajectory, kind retimed)")
    parser.add_argument("--controller", default="ltv-mpc", help="lqr | ltv-mpc | nmpc | nmpc-ms | nmpc-rti (default ltv-mpc)")
    parser.add_argument("--scene", default=None,
                        help="scene name or YAML path for the keep-outs (default: the trajectory's scene; 'none' for no keep-outs)")
    parser.add_argument("--out", type=Path, default=Path("track_out"), help="output directory (default ./track_out)")
    parser.add_argument("--robot", default=None, help="robot name or YAML/URDF (default: the trajectory's, else astrobee_arm)")
    parser.add_argument("--dt", type=argtypes.positive, default=0.1, help="controller step [s] (default 0.1)")
    parser.add_argument("--horizon", type=argtypes.positive_int, default=None,
                        help="MPC horizon in steps (controller default: 10)")
    parser.add_argument("--settle", type=argtypes.nonnegative, default=2.0,
                        help="seconds flown after the reference ends (default 2)")
    parser.add_argument("--substeps", type=argtypes.positive_int, default=10,
                        help="plant RK4 steps per controller step (default 10)")
    parser.add_argument("--no-saturation", action="store_true", help="do not clip inputs to the actuator limits")
    parser.add_argument("--joints", default=None, help="arm joint targets for a base-only reference, e.g. 0.785,0")
    parser.add_argument("--payload", type=argtypes.nonnegative, default=0.0,
                        help="payload held at the end-effector [kg]")
    parser.add_argument("--noise", type=argtypes.nonnegative, default=0.0,
                        help="std of Gaussian state noise seen by the controller (>= 0)")
    parser.add_argument("--disturbance", default=None, help="constant body force on the base [N], e.g. 0.05,0,0")
    parser.add_argument("--accept-approximate", action="store_true",
                        help="fly a trajectory that was planned only approximately (it ends short of its goal)")
    rt = parser.add_argument_group("real time (docs/errors.md)")
    rt.add_argument("--delay", default="step", metavar="MODEL",
                    help="computation delay: step (inputs land one control step late, default), measured, none, "
                         "or a fixed latency in seconds")
    rt.add_argument("--deadline", type=argtypes.positive, default=None, metavar="S",
                    help="step deadline [s] (default: --dt)")
    rt.add_argument("--no-budgets", action="store_true", help="no real-time iteration caps or wall-clock guard")
    fi = parser.add_argument_group("injected faults (the scenario's faults: section; docs/errors.md)")
    fi.add_argument("--solver-fault", default=None, metavar="KIND[:P][@K,..]",
                    help="solver fails (nan | timeout | infeasible) with probability P per step and/or at steps K, "
                         "e.g. nan:0.1 or timeout@5,20")
    fi.add_argument("--degrade", default=None, metavar="T[:SCALE[:INPUTS]]",
                    help="from t = T s the force/torque limits x SCALE (default 0.5; INPUTS force,torque,joint_torque)")
    fi.add_argument("--mismatch", default=None, metavar="MASS[,INERTIA]",
                    help="plant masses x (1 + MASS), inertias x (1 + INERTIA) relative to the controller's model")
    fi.add_argument("--unknown-payload", action="store_true",
                    help="the --payload is on the plant only: the controller's model does not know it")
    fi.add_argument("--impulse", action="append", default=[], metavar="T:JX,JY,JZ",
                    help="an impulse [N s] on the base at t = T s (repeatable)")
    fi.add_argument("--fault-seed", type=argtypes.seed, default=None, help="seed of the random faults (default: --seed)")


def _floats(text: str | None, field: str, n: int | None = None) -> np.ndarray | None:
    if text is None:
        return None
    try:
        values = np.array([float(v) for v in text.split(",")])
    except ValueError:
        raise InputError(field, text, "expected comma-separated numbers") from None
    if n is not None and values.size != n:
        raise InputError(field, text, f"expected {n} numbers")
    if not np.all(np.isfinite(values)):
        raise InputError(field, text, "numbers must be finite")
    return values


def check_reference(reference: Trajectory, path, accept_approximate: bool) -> None:
    """A reference must be timed, and exact unless asked for explicitly (see ``plan --accept-approximate``)."""
    if reference.meta.get("timing") == UNTIMED:
        raise InputError("--trajectory", str(path), f"is an untimed {reference.kind} path (t = waypoint index); "
                                                   "fly the re-timed one (retimed.npz)")
    if reference.meta.get("approximate") and not accept_approximate:
        left = reference.meta.get("goal_distance_m")
        raise InputError("--trajectory", str(path), "was planned only approximately"
                         + (f" (ends {left:.3f} m from its goal)" if isinstance(left, (int, float)) else "")
                         + "; --accept-approximate flies it anyway")


def check_steps(duration: float, dt: float) -> int:
    """Controller steps of a flight of ``duration`` s at ``dt``, at most MAX_STEPS."""
    steps = int(np.ceil(duration / dt))
    if steps > MAX_STEPS:
        raise InputError("--trajectory", f"{duration:.6g} s at --dt {dt:g}",
                         f"{steps} controller steps, more than the {MAX_STEPS} allowed in one flight "
                         "(a longer step or a shorter reference)")
    return steps


def fault_section(args) -> dict:
    """The ``faults:`` section (:mod:`ompl_lqr.mission.fault_specs`) the fault flags describe."""
    doc: dict = {"seed": args.fault_seed if args.fault_seed is not None else max(int(args.seed), 0)}
    if args.solver_fault:
        text, steps = (args.solver_fault.split("@", 1) + [""])[:2]
        kind, prob = (text.split(":", 1) + [None])[:2]
        doc["solver"] = {"kind": kind.strip(), "steps": [int(v) for v in _floats(steps, "--solver-fault")]
                         if steps else [], "probability": float(_floats(prob, "--solver-fault")[0]) if prob else 0.0}
        if not prob and not steps:
            raise InputError("--solver-fault", args.solver_fault, "give a probability (nan:0.1) and/or steps (nan@5,20)")
    if args.degrade:
        parts = args.degrade.split(":")
        doc["actuator"] = {"at": float(_floats(parts[0], "--degrade")[0])}
        if len(parts) > 1:
            doc["actuator"]["scale"] = float(_floats(parts[1], "--degrade")[0])
        if len(parts) > 2:
            doc["actuator"]["inputs"] = [g.strip() for g in parts[2].split(",")]
    if args.mismatch or args.unknown_payload:
        values = _floats(args.mismatch, "--mismatch") if args.mismatch else np.zeros(1)
        if values.size > 2:
            raise InputError("--mismatch", args.mismatch, "expected MASS or MASS,INERTIA")
        doc["mismatch"] = {"mass": float(values[0]), "inertia": float(values[-1] if values.size > 1 else 0.0),
                           "payload_known": not args.unknown_payload}
    if args.impulse:
        times, impulses = [], []
        for text in args.impulse:
            when, _, vec = text.partition(":")
            times.append(float(_floats(when, "--impulse")[0]))
            impulses.append(tuple(_floats(vec, "--impulse", 3)))
        if len(set(impulses)) > 1:
            raise InputError("--impulse", args.impulse, "give the same impulse vector for every time")
        doc["impulse"] = {"impulse": list(impulses[0]), "times": times}
    return doc


def run(args) -> int:
    from ..control import make_controller
    from ..control.faults import perturbed_robot
    from ..control.realtime import ComputationDelay, compensated, realtime_settings
    from ..control.reference import full_state_reference
    from ..control.simulator import simulate
    from ..mission.fault_specs import FaultsSpec
    from ..model import RobotModel
    from ..scene.scene import Scene

    check_output_dir(args.out)
    faults = FaultsSpec.from_dict(fault_section(args), "command-line fault flags").plan()
    delay = ComputationDelay.parse(args.delay)
    reference = Trajectory.load(args.trajectory)
    check_reference(reference, args.trajectory, args.accept_approximate)
    duration = reference.duration + args.settle
    steps = check_steps(duration, args.dt)
    robot = RobotModel.load(args.robot or reference.meta.get("robot", "astrobee_arm"),
                            attitude=reference.meta.get("attitude_form", "euler"))
    if "chart_centre" in reference.meta:     # a so3 plan's states are rotation vectors about it
        robot.set_chart_centre(reference.meta["chart_centre"])
    mm = faults.mismatch
    plant = perturbed_robot(robot, mm.mass, mm.inertia) if mm.active else robot
    if args.payload:
        plant.set_payload(args.payload)
        robot.set_payload(args.payload if mm.payload_known else 0.0)
    joints = _floats(args.joints, "--joints", robot.n_joints)
    reference = full_state_reference(reference, robot, joint_targets=joints)
    scene_name = args.scene if args.scene is not None else reference.meta.get("scene")
    scene = None if scene_name is None or str(scene_name).lower() == "none" else Scene.load(scene_name)
    ellipsoids = scene.keepouts.as_ellipsoids() if scene is not None else None   # meshes by enclosing ellipsoids
    settings = {"dt": args.dt}
    if ellipsoids is not None:
        settings["keepouts"] = ellipsoids
    if args.horizon is not None:
        settings["horizon"] = args.horizon
    if args.controller == "lqr":
        settings.pop("horizon", None)
    deadline = args.deadline if args.deadline is not None else args.dt
    if not args.no_budgets:
        settings = {**realtime_settings(args.controller, deadline), **settings}
    controller = compensated(faults.wrap(make_controller(args.controller, robot, **settings)), robot, delay, args.dt)
    disturbance = None
    if args.disturbance is not None:
        disturbance = np.zeros(robot.nu)
        disturbance[:3] = _floats(args.disturbance, "--disturbance", 3)
    print(f"flying {args.trajectory} ({reference.duration:.1f} s, {len(reference)} samples) with {args.controller} "
          f"on {robot.name}" + (f" in scene {scene_name}" if scene is not None else "") + f": {steps} steps")

    def progress(k, n):
        if k % max(1, n // 4) == 0:
            log.info("step %d / %d", k, n)

    sim = simulate(plant, controller, reference, duration=duration, dt=args.dt, substeps=args.substeps,
                   saturate=not args.no_saturation, disturbance=disturbance,
                   state_noise=args.noise if args.noise > 0 else None, rng=np.random.default_rng(args.seed),
                   keepouts=ellipsoids, progress=progress, delay=delay, deadline=deadline, faults=faults)
    sim.meta.update(controller=args.controller, trajectory=str(args.trajectory), robot=robot.name,
                    scene=str(scene_name) if scene is not None else "none", seed=args.seed)
    paths = sim.save(args.out, stem="flown")
    from ..viz.control_plots import plot_tracking

    margin = sim.keepout_margin if np.all(np.isfinite(sim.keepout_margin)) else None
    paths["plot"] = plot_tracking(sim.to_trajectory(), reference, args.out / "tracking.png", robot.layout,
                                  title=f"{args.controller}: reference (dashed) vs flown (solid)", keepout_margin=margin)
    s = sim.summary()
    st = s["solve_time_ms"]
    print(f"position error rms {s['position_error_m']['rms']:.4f} m, max {s['position_error_m']['max']:.4f} m, "
          f"final {s['position_error_m']['final']:.4f} m; solve time median {st['median']:.2f} ms, p95 {st['p95']:.2f} ms; "
          f"statuses {s['status_counts']}"
          + (f"; min keep-out margin {s['min_keepout_margin']:.3f} ({s['keepout_violated_steps']} steps inside)"
             if margin is not None else ""))
    rt = s["realtime"]
    print(f"real time: delay {rt['delay']}, deadline {rt['deadline_ms']:g} ms, {rt['misses']} misses, computation "
          f"p99 {rt['compute_ms']['p99']:.2f} ms, max {rt['compute_ms']['max']:.2f} ms, guard bound "
          f"{rt['time_guard_steps']} steps" + (f"; injected: {s['faults']}" if "faults" in s else ""))
    for key, p in paths.items():
        print(f"  {key}: {p}")
    return 0
