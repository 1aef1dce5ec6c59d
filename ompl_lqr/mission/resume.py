"""``ompl-lqr assemble --resume``: continue a stopped mission after its last finished leg.

The earlier run's ``summary.json`` lists its legs in order; the longest prefix of legs with status
"ok" whose files are all on disk is kept. Each kept leg is replayed through the mission's own
bookkeeping (:meth:`AssemblyMission.book_leg`) with its saved flown trajectory, which restores the
mission clock, every part's events, the payload (a part held after a grasp) and the keep-outs (the
parts released so far, and the scenario events up to each leg's end); the robot continues from the last kept leg's final flown state. Every
later leg's folder is removed, and the mission flies on from the next leg. The report then covers
all legs, kept and new.

A resume must fly the same mission: the scenario (``scenario.yaml``) and the seed must match the
earlier run's, or :class:`~ompl_lqr.errors.InputError` asks for a clean start. With the
reproducible defaults (iteration planning budgets, a fixed computation delay; :mod:`.runstate`) a
resumed run's legs are the legs a straight run would have flown.
"""
from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import yaml

from ..atomic import atomic_path
from ..errors import InputError
from ..trajectory import Trajectory
from ..yamlfile import as_schema_reads, roundtrip
from .report import TRAJECTORY_KINDS


def save_waypoints(path: Path, times: np.ndarray, points: np.ndarray) -> Path:
    """The re-timing set-points of a leg (Fig. 6) next to its trajectories."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, times=np.asarray(times, float), points=np.asarray(points, float))
    return Path(path)


def restore(mission, result, previous: dict):
    """Replay the earlier run's finished legs into ``result`` (see the module doc); returns the
    robot state and the keep-outs to continue from."""
    from .results import LegResult

    out, sc = mission.out_dir, mission.scenario
    _check_same_mission(out, sc, mission.seed, previous)
    x, keep = sc.start_state(mission.robot), sc.initial_keepouts()
    kept = _finished_prefix(out, previous.get("legs", []), len(result.tasks))
    for doc in kept:
        leg = LegResult(**{k: doc[k] for k in LegResult.__dataclass_fields__ if k in doc})
        task = result.tasks[leg.part]
        mission.begin_leg(result, task, leg.kind)
        trajectories = {kind: Trajectory.load(out / path) for kind, path in leg.files.items() if kind in TRAJECTORY_KINDS}
        t0 = result.timeline.end_time     # the scenario events up to the leg's end, as the run applied them
        mission.events.start_leg(leg.index, t0)
        keep = mission.events.up_to(keep, t0 + trajectories["flown"].duration - 1e-6)
        mission.charts.use(trajectories["flown"])     # so3: the chart the leg flew in (charts.py)
        keep, _ = mission.book_leg(leg, task, trajectories["flown"], keep, result)
        result.legs.append(leg)
        result.trajectories[leg.name] = trajectories
        if "waypoints" in leg.files:
            with np.load(out / leg.files["waypoints"]) as d:
                result.waypoints[leg.name] = (d["times"], d["points"])
        if "flown_log" in leg.files:
            with np.load(out / leg.files["flown_log"]) as d:
                for name, store in (("compute_time", result.compute_times), ("cpu_time", result.cpu_times)):
                    if name in d.files:
                        store[leg.name] = d[name]
        x = mission.charts.leave(trajectories["flown"].x[-1].copy())
    names = {doc["name"] for doc in kept}
    legs_dir = out / "legs"
    if legs_dir.is_dir():
        for folder in legs_dir.iterdir():
            if folder.is_dir() and folder.name not in names:
                shutil.rmtree(folder)
    result.resumed_legs = len(kept)
    return x, keep


def _check_same_mission(out: Path, scenario, seed: int, previous: dict) -> None:
    path = out / "scenario.yaml"
    try:
        earlier = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError):
        raise InputError("--resume", str(out), "the earlier run left no readable scenario.yaml; "
                         "rerun without --resume to start clean") from None
    read = as_schema_reads(earlier, lambda doc: type(scenario).from_dict(doc, source="the earlier run's scenario.yaml"))
    if read != roundtrip(scenario.to_dict()):
        raise InputError("--resume", str(out), "the earlier run flew another scenario (scenario.yaml differs); "
                         "rerun without --resume to start clean, or give the same scenario and options")
    if previous.get("seed") is not None and int(previous["seed"]) != int(seed):
        raise InputError("--resume", str(out), f"the earlier run used --seed {previous['seed']}, not {seed}")


def _finished_prefix(out: Path, legs: list, n_parts: int) -> list[dict]:
    """The earlier legs 0, 1, 2, ... that finished "ok" with every file on disk."""
    kept = []
    for i, doc in enumerate(legs):
        if not isinstance(doc, dict) or doc.get("index") != i or doc.get("status") != "ok" or i >= 4 * n_parts:
            break
        files = doc.get("files") or {}
        if "flown" not in files or not all((out / p).is_file() for p in files.values()):
            break
        kept.append(doc)
    return kept
