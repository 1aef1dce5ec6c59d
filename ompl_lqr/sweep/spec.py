"""The sweep spec: a YAML file naming a base scenario (or scene), the factors to vary and how.

Schema (pydantic v2, unknown keys rejected; every problem raises :class:`~ompl_lqr.errors.SceneError`
naming the dotted field, e.g. ``grid.controller[1]``, and the value)::

    name: two_part_seeds
    kind: mission              # mission: one closed-loop assembly mission per run (base: a scenario)
                               # plan: one leg planned, smoothed and re-timed per run (base: a scene)
    base: pyramid_assembly     # shipped name or file (relative to this file)
    seed: 1                    # the sweep seed: run i's seed derives from (seed, i)
    repeat: 10                 # runs per design point, each with its own seed
    set:                       # every run: factor or dotted path -> value
      parts: 2
      planner.options.params.stop_on_first: true
    grid:                      # cross product of the levels
      controller: [nmpc, ltv-mpc]
      planner:                 # a level may be a case: a label and several fields set together
        - rrtconnect
        - {case: lqr_rrtstar_first, set: {planner: lqr_rrtstar, planner.options.params.stop_on_first: true}}
    sample:                    # random draws: run j of a grid cell gets draw j (the same for every cell)
      count: 50
      seed: 4
      factors:
        payload_mass: {uniform: [0.5, 1.5]}
        mass_error: {normal: [0.0, 0.1]}        # mean, standard deviation
        planner: {choice: [lqr_rrtstar, rrtconnect]}
    seed_fields: [faults.seed] # document fields that get the run's seed (random faults: a stream per run)
    metrics: [success, min_clearance_m]         # columns to keep (default: every metric of the kind)
    timeout_s: 600             # a run still going after this is killed and recorded as "timeout"
    isolate: fork              # fork: every run in a forked child of its warm worker; none: in the worker

Factors (``set``/``grid``/``sample`` keys) are named factors or dotted paths (:mod:`.factors`).
"""
from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field, ValidationError, model_validator

from .. import resources
from ..errors import SceneError
from ..scene.schema import Finite, NonNegative, Positive, Spec
from ..yamlfile import read_mapping, validation_error

MAX_RUNS = 200_000


class Distribution(Spec):
    """One of: ``uniform: [low, high]``, ``normal: [mean, std]``, ``integers: [low, high]`` (both
    included), ``choice: [a, b, ...]``; ``size: n`` draws a list of n numbers instead of one;
    ``offset: true`` adds the draw to the base document's value (``start.position`` with
    ``normal: [0, 0.01], size: 3, offset: true``: a 1 cm start error per axis)."""

    uniform: tuple[Finite, Finite] | None = None
    normal: tuple[Finite, NonNegative] | None = None
    integers: tuple[int, int] | None = None
    choice: Annotated[list[Any], Field(min_length=1)] | None = None
    size: Annotated[int, Field(ge=1, le=1000)] | None = None
    offset: bool = False

    @model_validator(mode="after")
    def _one_kind(self):
        given = [k for k in ("uniform", "normal", "integers", "choice") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(f"give exactly one of uniform, normal, integers, choice (got {given or 'none'})")
        for k in ("uniform", "integers"):
            bounds = getattr(self, k)
            if bounds is not None and bounds[0] > bounds[1]:
                raise ValueError(f"{k}: low {bounds[0]} is above high {bounds[1]}")
        if self.choice is not None and (self.size is not None or self.offset):
            raise ValueError("size and offset go with uniform, normal or integers, not choice")
        return self

    @property
    def kind(self) -> str:
        return next(k for k in ("uniform", "normal", "integers", "choice") if getattr(self, k) is not None)

    def draw(self, rng):
        """One value from ``rng`` (a numpy Generator): a plain float/int/choice, or a list of ``size``."""
        n = self.size
        if self.uniform is not None:
            v = rng.uniform(*self.uniform, size=n)
        elif self.normal is not None:
            v = rng.normal(*self.normal, size=n)
        elif self.integers is not None:
            v = rng.integers(self.integers[0], self.integers[1], size=n, endpoint=True)
        else:
            return self.choice[int(rng.integers(len(self.choice)))]
        return np.asarray(v).tolist()


class SampleSpec(Spec):
    count: Annotated[int, Field(ge=1, le=MAX_RUNS)]
    seed: Annotated[int, Field(ge=0, lt=2**63)] = 0
    factors: Annotated[dict[str, Distribution], Field(min_length=1)]


class SweepSpec(Spec):
    """A validated sweep spec; build with :meth:`load`, :meth:`from_yaml` or :meth:`from_dict`."""

    name: Annotated[str, Field(min_length=1, pattern=r"^[\w.-]+$")]
    description: str = ""
    kind: Literal["mission", "plan"] = "mission"
    base: Annotated[str, Field(min_length=1)]
    seed: Annotated[int, Field(ge=0, lt=2**63)] = 1
    repeat: Annotated[int, Field(ge=1, le=MAX_RUNS)] = 1
    set: dict[str, Any] = {}
    grid: dict[str, Annotated[list[Any], Field(min_length=1)]] = {}
    sample: SampleSpec | None = None
    seed_fields: list[Annotated[str, Field(pattern=r"^[A-Za-z_][\w-]*(\.[A-Za-z_][\w-]*|\[\d+\])*$")]] = []
    metrics: Annotated[list[str], Field(min_length=1)] | None = None
    timeout_s: Positive | None = None
    isolate: Literal["fork", "none"] = "fork"

    @property
    def cells(self) -> int:
        """Grid cells (1 without a grid)."""
        n = 1
        for levels in self.grid.values():
            n *= len(levels)
        return n

    @property
    def run_count(self) -> int:
        return self.cells * (self.sample.count if self.sample else 1) * self.repeat

    # ------------------------------------------------------------------ loading
    @classmethod
    def from_dict(cls, doc: dict, source: str = "<dict>") -> "SweepSpec":
        try:
            spec = cls.model_validate(doc)
        except ValidationError as exc:
            raise validation_error(exc, source) from None
        spec._check_factors(source)
        return spec

    def _check_factors(self, source: str) -> None:
        """Cases well formed, no grid level twice, each factor in one place, a bounded number of runs."""
        for key, levels in self.grid.items():
            labels = []
            for i, level in enumerate(levels):
                where = f"grid.{key}[{i}]"
                if is_case(level):
                    for extra in sorted(set(level) - {"case", "set"}):
                        raise SceneError(f"{where}.{extra}", level[extra], "a case has only case (its label) and set "
                                         f"(in {source})")
                    if not isinstance(level["case"], str) or not level["case"]:
                        raise SceneError(f"{where}.case", level["case"], f"a case's label is a non-empty text (in {source})")
                    if not isinstance(level.get("set"), dict) or not level["set"]:
                        raise SceneError(f"{where}.set", level.get("set"), "a case sets a mapping of factors or "
                                         f"paths to values (in {source})")
                label = repr(level_label(level))
                if label in labels:
                    raise SceneError(where, level_label(level), f"this level is given more than once (in {source})")
                labels.append(label)
        places = {"set": self.set, "grid": self.grid, "sample.factors": self.sample.factors if self.sample else {}}
        seen: dict[str, str] = {}
        for where, keys in places.items():
            for key in keys:
                if key in seen:
                    raise SceneError(f"{where}.{key}", keys[key], f"factor {key!r} is in {seen[key]} too: give it "
                                     f"in one place (in {source})")
                seen[key] = where
        if self.run_count > MAX_RUNS:
            raise SceneError("repeat", self.repeat, f"{self.run_count} runs: a sweep has at most {MAX_RUNS} (in {source})")

    @classmethod
    def from_yaml(cls, path: str | Path) -> "SweepSpec":
        path = Path(path)
        spec = cls.from_dict(read_mapping(path, "spec", "sweep spec", SceneError), str(path))
        base = path.parent / spec.base
        if base.suffix in (".yaml", ".yml") and base.is_file():   # a base file next to the spec
            spec = spec.model_copy(update={"base": str(base)})
        return spec

    @classmethod
    def load(cls, name_or_path: str | Path) -> "SweepSpec":
        """A spec file, or a shipped spec by name (``data/sweeps/<name>.yaml``)."""
        path = Path(name_or_path)
        if path.suffix in (".yaml", ".yml") or path.exists():
            return cls.from_yaml(path)
        shipped = resources.data_dir() / "sweeps" / f"{name_or_path}.yaml"
        if not shipped.is_file():
            raise SceneError("spec", str(name_or_path), "no such file and no shipped sweep spec of that name "
                             f"({', '.join(shipped_specs())})")
        return cls.from_yaml(shipped)

    def to_dict(self) -> dict:
        """The spec as a mapping (what ``spec.yaml`` holds): every field, the unset optional ones left out."""
        return self.model_dump(mode="json", exclude_none=True)


def is_case(level) -> bool:
    """A grid level that sets several fields: ``{case: label, set: {factor or path: value, ...}}``."""
    return isinstance(level, dict) and "case" in level


def level_label(level):
    """What a level is called in the table: a case's label, else the value itself."""
    return level["case"] if is_case(level) else level


def shipped_specs() -> list[str]:
    folder = resources.data_dir() / "sweeps"
    return sorted(p.stem for p in folder.glob("*.yaml")) if folder.is_dir() else []
