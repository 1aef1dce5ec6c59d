"""Named planner configurations: one YAML file per name in ``planners/`` (see planners/README.md).

A file holds ``name`` (= the file stem), ``planner`` (``LQRRRTstar``, ``og.<OMPL class>`` or, for
the kinodynamic problem of :mod:`.kinodynamic`, ``oc.<OMPL control planner>``), ``objective``
(``lqr`` | ``path_length``), ``description``, ``params`` (for OMPL classes the parameters OMPL
declares for the class, by their declared names, checked against the declared ranges by
:mod:`.ompl_params`; for ours the planner rows of :data:`~.parameters.PARAMETERS`) and, for ours,
an optional ``space`` section (the space rows: dt, steer_steps, Q, R, ...) the configuration plans
with. Everything is checked when the file is read; overrides given to :func:`make_planner` go to the
planner or the space by the table, and are checked the same way.

``make_planner(name, si, space)`` builds the planner, ``make_objective(name, si, space)`` its
objective, ``list_planners()`` the known names; the CLI, the benchmark and Python use the same files.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path


from .. import resources
from ..errors import InputError
from ..yamlfile import read_mapping
from . import ompl_params, parameters
from .planner import LQRRRTstar

OBJECTIVES = ("lqr", "path_length")
OURS = "LQRRRTstar"


@dataclass(frozen=True)
class PlannerConfig:
    name: str
    planner: str
    objective: str = "lqr"
    description: str = ""
    params: dict = field(default_factory=dict)
    space: dict = field(default_factory=dict)
    path: Path | None = None

    @property
    def is_ours(self) -> bool:
        return self.planner == OURS

    @property
    def is_control(self) -> bool:
        """An OMPL control planner (``oc.``): it plans on a control SpaceInformation (.kinodynamic)."""
        return self.planner.startswith("oc.")


def _dir(directory) -> Path:
    return Path(directory) if directory is not None else resources.planners_dir()


def list_planners(directory=None) -> list[str]:
    """The configuration names (file stems) in ``directory`` (default: the shipped planners/)."""
    return sorted(p.stem for p in _dir(directory).glob("*.yaml"))


def load_config(name_or_path, directory=None) -> PlannerConfig:
    """A configuration by name (or a YAML file path), validated. Parsed once per file version
    (path, modification time, size): a sweep checks thousands of runs' planners, each read ~10 ms."""
    path = Path(str(name_or_path))
    if path.suffix not in (".yaml", ".yml"):
        path = _dir(directory) / f"{name_or_path}.yaml"
        if not path.is_file():
            raise InputError("planner", name_or_path, f"unknown planner; known: {', '.join(list_planners(directory))}")
    try:
        stat = path.stat()
    except OSError:
        return parse_config(path)          # reports the unreadable file
    key = (str(path.resolve()), stat.st_mtime_ns, stat.st_size)
    if key not in _PARSED:
        _PARSED[key] = parse_config(path)
    cfg = _PARSED[key]
    return replace(cfg, params=dict(cfg.params), space=dict(cfg.space))   # callers may not share the dicts


_PARSED: dict = {}


def parse_config(path: Path) -> PlannerConfig:
    doc = read_mapping(path, "planner file", "planner configuration")
    allowed = {"name", "planner", "objective", "description", "params", "space"}
    unknown = sorted(set(doc) - allowed)
    if unknown:
        raise InputError(f"{path.name}: {unknown[0]}", doc[unknown[0]], f"unknown field; allowed: {sorted(allowed)}")
    name = doc.get("name", Path(path).stem)
    if name != Path(path).stem:
        raise InputError(f"{path.name}: name", name, f"must equal the file name {Path(path).stem!r}")
    planner = doc.get("planner")
    if not isinstance(planner, str) or not (planner == OURS or planner[:3] in ("og.", "oc.")):
        raise InputError(f"{path.name}: planner", planner,
                         f"must be {OURS!r}, 'og.<OMPL planner class>' or 'oc.<OMPL control planner class>'")
    if planner != OURS and not isinstance(getattr(_ompl_module(planner), planner[3:], None), type):
        raise InputError(f"{path.name}: planner", planner, f"no such class in {_ompl_module(planner).__name__}")
    objective = doc.get("objective", "lqr")
    if objective not in OBJECTIVES:
        raise InputError(f"{path.name}: objective", objective, f"must be one of {OBJECTIVES}")
    params = doc.get("params") or {}
    space = doc.get("space") or {}
    for key, value in (("params", params), ("space", space)):
        if not isinstance(value, dict):
            raise InputError(f"{path.name}: {key}", value, "must be a mapping")
    if space and planner != OURS:
        raise InputError(f"{path.name}: space", space, f"only {OURS} takes a space section")
    if planner == OURS:
        _check_section(path.name, "params", "planner", params, "an LQR-RRT* parameter")
        _check_section(path.name, "space", "space", space, "an LQRSpace setting")
    else:
        ompl_params.check(planner[3:], params, f"{path.name}: params", module=planner[:2])
    return PlannerConfig(name, planner, objective, str(doc.get("description", "")), dict(params), dict(space), Path(path))


def _check_section(file: str, key: str, section: str, values: dict, owner: str) -> None:
    try:
        parameters.check(section, values, owner)
    except InputError as exc:
        raise type(exc)(f"{file}: {key}.{exc.field}", exc.value, exc.reason) from None


def _ompl_module(planner: str):
    from ompl import control as oc
    from ompl import geometric as og

    return oc if planner.startswith("oc.") else og


def make_planner(name, si, space, checker=None, directory=None, **overrides):
    """An ``ob.Planner`` for configuration ``name`` on ``si``; ``overrides`` replace params.

    For LQR-RRT*, ``checker`` is the :class:`PositionChecker` (default: the one installed on ``si``
    by :func:`ompl_lqr.planning.validity.install`); a ``space`` section (and overrides that are
    space settings) gives it its own LQRSpace.
    """
    cfg = load_config(name, directory)
    if cfg.is_ours:
        checker = checker if checker is not None else _installed_checker(si)
        try:
            extra_params, extra_space = parameters.split(overrides)
            settings = {**cfg.space, **extra_space}
            plan_space = space.replace(**settings) if settings else space
            return LQRRRTstar(si, plan_space, checker, name=cfg.name, **{**cfg.params, **extra_params})
        except InputError as exc:
            raise type(exc)(f"{cfg.name}: {exc.field}", exc.value, exc.reason) from None
    module = _ompl_module(cfg.planner)
    settings = ompl_params.check(cfg.planner[3:], {**cfg.params, **overrides}, f"{cfg.name}: params",
                                 module=cfg.planner[:2])
    if cfg.is_control and not isinstance(si, module.SpaceInformation):
        raise InputError("planner", cfg.name, f"{cfg.planner} plans in control space: use "
                         "ompl_lqr.planning.kinodynamic.KinodynamicProblem (a control SpaceInformation)")
    planner = getattr(module, cfg.planner[3:])(si)
    planner.setName(cfg.name)
    for key, (setter, value) in settings.items():
        try:
            getattr(planner, setter)(value)
        except (TypeError, AttributeError) as exc:
            raise InputError(f"{cfg.name}: params.{key}", value, f"rejected by {setter}() ({exc})") from None
    return planner


def make_objective(name, si, space, directory=None):
    """The optimisation objective configuration ``name`` plans with."""
    cfg = name if isinstance(name, PlannerConfig) else load_config(name, directory)
    if cfg.objective == "lqr":
        from .objective import LQRObjective

        return LQRObjective(si, space)
    from ompl import base as ob

    return ob.PathLengthOptimizationObjective(si)


def _installed_checker(si):
    vc = si.getStateValidityChecker()
    checker = getattr(vc, "checker", None)
    if checker is None:
        raise InputError("checker", type(vc).__name__,
                         "LQR-RRT* needs a PositionChecker: pass checker= or install one with validity.install()")
    return checker
