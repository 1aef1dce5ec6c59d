"""One sweep, from the spec to the results table and the report.

The output folder holds ``spec.yaml`` (the validated spec), ``base.yaml`` (the base document the
runs patch), ``versions.json``, the results table (:mod:`.results`), ``report.md`` and its
figures. ``resume`` continues a sweep in the same folder: every run with an ok / failed /
timeout row is skipped, runs with an ``error`` row (the worker died, a bug) run again; the folder
must hold the same spec and base document.
"""
from __future__ import annotations

import logging
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from ..atomic import write_json, write_text
from ..errors import InputError
from ..yamlfile import as_schema_reads, read_mapping, roundtrip
from . import results as rs
from .design import Design, Run
from .metrics import metric_names
from .spec import SweepSpec

log = logging.getLogger(__name__)
DONE = ("ok", "failed", "timeout")     # statuses --resume skips


@dataclass
class SweepOutcome:
    out: Path
    total: int
    skipped: int = 0
    ran: int = 0
    counts: Counter = field(default_factory=Counter)   # status -> rows, over the whole table
    wall_time_s: float = 0.0          # the whole sweep ...
    startup_s: float = 0.0            # ... of which starting the executor (Ray and its workers)
    workers: int = 1
    executor: str = "serial"
    report: Path | None = None

    @property
    def success_rate(self) -> float:
        rows = sum(self.counts.values())
        return self.counts["ok"] / rows if rows else float("nan")


def load_base(spec: SweepSpec) -> tuple[dict, Path]:
    """The base document of ``spec`` (a scenario's full mapping, or a scene file's) and its folder."""
    from .. import resources
    from ..errors import SceneError

    if spec.kind == "mission":
        from ..mission.scenario import Scenario

        try:
            return Scenario.load(spec.base).to_dict(), Path(".")
        except SceneError as exc:
            if exc.field == "scenario":   # not found / unreadable: say it of the spec's field
                raise SceneError("base", spec.base, exc.reason) from None
            raise
    path = Path(spec.base)
    if not (path.suffix in (".yaml", ".yml") or path.exists()):
        path = resources.scene_file(spec.base)
    return read_mapping(path, "base", "scene", SceneError), path.parent


def plan(spec: SweepSpec) -> Design:
    """The validated design of ``spec``: every run's document checked, the metrics known."""
    base, base_dir = load_base(spec)
    design = Design(spec, base, base_dir)
    known = metric_names(spec.kind)
    for i, name in enumerate(spec.metrics or []):
        if name not in known:
            raise InputError(f"metrics[{i}]", name, f"not a {spec.kind} metric; known: {', '.join(known)}")
    design.validate()
    return design


def run_sweep(spec: SweepSpec, out: str | Path, *, serial: bool = False, workers: int | None = None,
              address: str | None = None, resume: bool = False, progress: bool = True, keep_runs: bool = False,
              report: bool = True, quiet_workers: bool = True, design: Design | None = None) -> SweepOutcome:
    """Run every run of ``spec`` not yet done in ``out`` and write the table and the report."""
    from .executors import RayExecutor, SerialExecutor
    from .workers import make_worker

    design = design or plan(spec)
    out = Path(out)
    runs = list(design.runs())
    table = rs.ResultsTable(out, rs.schema(spec.kind, factor_types(design, runs), spec.metrics))
    _claim(out, spec, design.base, resume)
    done = table.finished() if resume else {}
    todo = [run for run in runs if done.get(run.index) not in DONE]
    outcome = SweepOutcome(out, len(runs), skipped=len(runs) - len(todo), counts=Counter(
        status for run, status in done.items() if status in DONE))
    worker_args = dict(runs_dir=str(out / "runs") if keep_runs else None, quiet=quiet_workers)
    start = time.perf_counter()
    bar = _bar(len(runs), outcome.skipped, progress)
    try:
        if todo:
            executor = SerialExecutor(make_worker, design, **worker_args) if serial else \
                RayExecutor(make_worker, design, workers=workers, address=address,
                            log_to_driver=not quiet_workers, **worker_args)
            outcome.executor, outcome.workers = executor.name, executor.workers
            outcome.startup_s = time.perf_counter() - start
            with executor:
                for row in executor.map(todo, on_error=_error_row):
                    table.add(row)
                    outcome.ran += 1
                    outcome.counts[row["status"]] += 1
                    bar.set_postfix_str(_rate(outcome.counts), refresh=False)
                    bar.update(1)
    finally:
        bar.close()
        outcome.wall_time_s = time.perf_counter() - start
        table.compact()
        if report:
            from .report import write_report

            outcome.report = write_report(out)
    return outcome


def factor_types(design: Design, runs: list[Run]) -> dict[str, str]:
    return {key: rs.value_type([run.values.get(key) for run in runs]) for key in design.columns}


def _error_row(run: Run, message: str) -> dict:
    return {"run": run.index, "seed": run.seed, **run.values, "status": "error", "message": message}


def _claim(out: Path, spec: SweepSpec, base: dict, resume: bool) -> None:
    """Write the spec and base into ``out``; refuse a folder holding another sweep's results."""
    spec_doc = spec.to_dict()
    had = rs.read_results(out) is not None if out.is_dir() else False
    if had and not resume:
        raise InputError("--out", str(out), "holds the results of a sweep: --resume to continue it, "
                         "or choose another folder")
    if had:
        for name, mine in (("spec.yaml", spec_doc), ("base.yaml", base)):
            stored = read_mapping(out / name, "--resume", name) if (out / name).is_file() else None
            if _normalised(name, spec.kind, stored) != _normalised(name, spec.kind, roundtrip(mine)):
                raise InputError("--resume", str(out / name), "the spec or its base document changed since "
                                 "the sweep started: run the new spec in another --out")
    from .report import software_versions

    write_text(out / "spec.yaml", yaml.safe_dump(spec_doc, sort_keys=False))
    write_text(out / "base.yaml", yaml.safe_dump(base, sort_keys=False))
    write_json(out / "versions.json", software_versions())


def _normalised(name: str, kind: str, doc: dict | None):
    """``doc`` read through today's schema (:func:`~ompl_lqr.yamlfile.as_schema_reads`): a field
    added since the sweep started, with its default, is no change."""
    if doc is None:
        return None
    if name == "spec.yaml":
        return as_schema_reads(doc, lambda d: SweepSpec.from_dict(d, name))
    if kind == "mission":
        from ..mission.scenario import Scenario

        return as_schema_reads(doc, lambda d: Scenario.from_dict(d, name))
    return doc


def _rate(counts: Counter) -> str:
    rows = sum(counts.values())
    return f"success {counts['ok']}/{rows} ({100 * counts['ok'] / rows:.0f} %)" if rows else ""


def _bar(total: int, initial: int, enabled: bool):
    from tqdm.auto import tqdm

    return tqdm(total=total, initial=initial, unit="run", disable=not enabled, dynamic_ncols=True,
                desc="sweep")
