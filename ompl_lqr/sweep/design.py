"""The sweep's runs: the grid's cross product x the sample's draws x the repeats, each with its seed.

Run ``index`` = ((cell * draws) + draw) * repeat + replicate, cells in the grid's order (the last
factor fastest). Every random number of a run comes from seeds fixed by the spec alone, never by
the order or the machine the runs execute on:

* the run's seed: ``SeedSequence(spec.seed, spawn_key=(index,))`` (or the ``seed`` factor's value);
* draw ``j``'s values: ``SeedSequence(sample.seed, spawn_key=(j,))``, the factors in the spec's
  order, so draw j is the same in every grid cell (paired comparisons) and does not change when
  ``count`` grows.

A :class:`Run` carries its index, seed and factor values only (small, what is shipped to a worker
per run); :meth:`Design.document` rebuilds its document from the base, which a worker gets once.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from ..errors import InputError, SceneError
from . import factors as fx
from .spec import SweepSpec, is_case, level_label


@dataclass(frozen=True)
class Run:
    index: int
    seed: int
    values: dict = field(default_factory=dict)   # factor key -> value (grid, sampled, severity)

    @property
    def name(self) -> str:
        return f"run_{self.index:06d}"


def run_seed(sweep_seed: int, index: int) -> int:
    """Run ``index``'s seed in [1, 2**32): OMPL takes 32-bit seeds and refuses 0."""
    state = np.random.SeedSequence(int(sweep_seed), spawn_key=(int(index),)).generate_state(1, np.uint32)
    return int(state[0]) or 1


class Design:
    """The runs of ``spec`` over the base document ``base`` (a scenario's or scene's mapping)."""

    def __init__(self, spec: SweepSpec, base: dict, base_dir: str | Path = "."):
        self.spec, self.base, self.base_dir = spec, base, str(base_dir)
        self.kind = spec.kind
        self._fixed = [(fx.resolve(self.kind, k, f"set.{k}"), v) for k, v in spec.set.items()]
        self._grid = {k: fx.resolve(self.kind, k, f"grid.{k}") for k in spec.grid}
        self._cases = {k: {level["case"]: (i, [(fx.resolve(self.kind, p, f"grid.{k}[{i}].set.{p}"), v)
                                               for p, v in level["set"].items()])
                           for i, level in enumerate(levels) if is_case(level)} for k, levels in spec.grid.items()}
        for k, cases in self._cases.items():
            for i, items in cases.values():
                if any(f.name in fx.NO_FIELD for f, _ in items):
                    raise InputError(f"grid.{k}[{i}].set", [f.name for f, _ in items], "seed and severity "
                                     "are factors of their own, not fields a case sets")
        sampled = spec.sample.factors if spec.sample else {}
        self._sampled = {k: fx.resolve(self.kind, k, f"sample.factors.{k}") for k in sampled}
        for k, dist in sampled.items():
            if dist.offset and self._sampled[k].path is None:
                raise InputError(f"sample.factors.{k}.offset", True, f"{k} is not a field of the document: it "
                                 "has nothing to add the draw to")
        if "severity" in self._sampled or "seed" in self._sampled:
            raise InputError("sample.factors", sorted({"severity", "seed"} & set(sampled)),
                             "seed and severity are grid (or set) factors, not sampled ones")
        if spec.repeat > 1 and ("seed" in spec.grid or "seed" in spec.set):
            raise InputError("repeat", spec.repeat, "with explicit seeds every repeat would be the same run")

    # ------------------------------------------------------------------ the runs
    @property
    def columns(self) -> list[str]:
        """The factor columns of the results table, in spec order (``seed`` is always a column)."""
        keys = [k for k in self.spec.grid if k != "seed"] + list(self._sampled)
        return keys

    def __len__(self) -> int:
        return self.spec.run_count

    def runs(self) -> Iterator[Run]:
        spec = self.spec
        draws = spec.sample.count if spec.sample else 1
        cells = itertools.product(*spec.grid.values()) if spec.grid else [()]
        fixed = dict(spec.set)
        for c, levels in enumerate(cells):
            cell = {k: level_label(v) for k, v in zip(spec.grid, levels)}
            severity = cell.get("severity", fixed.get("severity", 1.0))
            for j in range(draws):
                drawn = self._draw(j, severity)
                for r in range(spec.repeat):
                    index = (c * draws + j) * spec.repeat + r
                    seed = cell.get("seed", fixed.get("seed"))
                    values = {k: v for k, v in cell.items() if k != "seed"}
                    values.update(drawn)
                    yield Run(index, int(seed) if seed is not None else run_seed(spec.seed, index), values)

    def _draw(self, j: int, severity) -> dict:
        if not self.spec.sample:
            return {}
        rng = np.random.default_rng(np.random.SeedSequence(self.spec.sample.seed, spawn_key=(j,)))
        out = {}
        for key, dist in self.spec.sample.factors.items():
            out[key] = _scaled(dist.draw(rng), severity)
        return out

    # ------------------------------------------------------------------ documents
    def document(self, run: Run) -> dict:
        """The run's base document with every factor written in (not validated)."""
        pairs = list(self._fixed)
        for key, value in run.values.items():
            case = self._cases.get(key, {}).get(value) if isinstance(value, str) else None
            pairs += case[1] if case else [(self._grid.get(key) or self._sampled[key], value)]
        offsets = {k for k, d in (self.spec.sample.factors.items() if self.spec.sample else ()) if d.offset}
        pairs = [(f, fx.added(fx.get_path(self.base, f.path), v, f.path) if f.name in offsets else v)
                 for f, v in pairs]
        pairs += [(fx.resolve(self.kind, path, f"seed_fields[{i}]"), run.seed)
                  for i, path in enumerate(self.spec.seed_fields)]
        return fx.apply(self.base, [(f, v) for f, v in pairs if f.name not in fx.NO_FIELD])

    def validate(self) -> None:
        """Build and validate every run's document (and its planner / controller names); the first
        problem is a SceneError naming the spec field that caused it and the value."""
        for run in self.runs():
            try:
                check_document(self.kind, self.document(run), self.base_dir, run.name)
            except InputError as exc:
                raise self._blame(exc, run) from None

    def _blame(self, exc: InputError, run: Run) -> SceneError:
        """``exc`` (about a document field) restated about the spec field that set it."""
        origins = [(f"set.{k}", k, v) for k, v in self.spec.set.items()]
        for k, v in run.values.items():
            case = self._cases.get(k, {}).get(v) if isinstance(v, str) else None
            if case:
                origins += [(f"grid.{k}[{case[0]}].set.{f.name}", f.name, value) for f, value in case[1]]
            elif k in self._grid:
                levels = [level_label(level) for level in self.spec.grid[k]]
                origins.append((f"grid.{k}[{levels.index(v)}]", k, v))
        origins += [(f"sample.factors.{k}", k, v) for k, v in run.values.items() if k in self._sampled]
        origins += [(f"seed_fields[{i}]", path, run.seed) for i, path in enumerate(self.spec.seed_fields)]
        doc_field = exc.field.split(" ")[0].lstrip("-")
        for where, key, value in origins:
            factor = self._grid.get(key) or self._sampled.get(key) or fx.resolve(self.kind, key, where)
            path = factor.path or factor.name
            if doc_field in (path, factor.name) or doc_field.startswith((path + ".", path + "[")) \
                    or path.startswith(doc_field + "."):
                sets = f"sets {exc.field}: " if doc_field != factor.name else ""
                return SceneError(where, value, f"{sets}{exc.reason}")
        return SceneError("base", self.spec.base, f"{run.name}: {exc}")


def _scaled(value, severity):
    """``value`` times ``severity`` when it is a number or a list of numbers (else unchanged)."""
    if severity == 1 or isinstance(value, bool):
        return value
    if isinstance(value, (int, float)):
        return float(value) * float(severity)
    if isinstance(value, list) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        return [float(v) * float(severity) for v in value]
    return value


def check_document(kind: str, doc: dict, base_dir: str = ".", source: str = "the run") -> Any:
    """The validated scenario (``mission``) or scene (``plan``) of ``doc``: its schema, and the
    leg's planner (name, parameters) and controller name (:mod:`ompl_lqr.mission.preflight`);
    InputErrors name the document field."""
    if kind == "mission":
        from ..mission.scenario import Scenario

        return Scenario.from_dict(doc, source)
    from ..mission.preflight import check_planner
    from ..scene.scene import Scene

    scene = Scene.from_dict(doc, base_dir=base_dir, source=source)
    try:
        check_planner(plan_settings(scene))
    except SceneError:
        raise
    except InputError as exc:
        raise InputError(exc.field, exc.value, f"{exc.reason} (in {source})") from None
    return scene


def plan_settings(scene):
    """A scene's ``planner:`` mapping read as the mission's PlannerSettings (name, time_per_leg,
    retries, smoothing, retime, options)."""
    from pydantic import ValidationError

    from ..mission.scenario import PlannerSettings
    from ..yamlfile import validation_error

    try:
        return PlannerSettings.model_validate(scene.planner)
    except ValidationError as exc:
        err = validation_error(exc, f"scene {scene.name}")
        raise SceneError(f"planner.{err.field}", err.value, err.reason) from None
