"""Read, extend and write OMPL benchmark logs (the text ``Benchmark.saveResultsToFile`` writes and
``ompl.tools.readBenchmarkLog`` turns into the Planner Arena database).

What the Benchmark cannot record from Python we add to the log, in the log's own format, before
the database is built, so the database looks as if OMPL had recorded it:

* run attributes (columns of ``runs``): the post-processed figures of every run (flown LQR cost,
  settling time, clearance, flown collision, ...) and, for LQR-RRT*, ``best cost`` / ``iterations``;
* progress rows for LQR-RRT* (a Python planner cannot declare progress properties): its
  ``best cost`` / ``iterations`` sampled every ``timeBetweenUpdates`` during the run
  (:class:`~.planners.ProgressSampler`), written like a stock optimising planner's;
* the planner's parameters as its configuration settings (``plannerConfigs.settings``).

The format (OMPL's Benchmark::saveResultsToStream): after the experiment header, ``N planners``,
then per planner: its name, ``K common properties`` + K ``name = value`` lines, ``P properties
for each run`` + P ``name TYPE`` lines, ``R runs`` + R lines of ``value; `` fields, then either
``.`` or ``Q progress properties for each run`` + Q lines, ``R runs`` + R lines of samples
``v1,...,vQ,;`` and ``.``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from ..atomic import atomic_path
from ..errors import OmplLqrError


@dataclass
class PlannerBlock:
    name: str
    common: list[str]                       # "name = value"
    properties: list[str]                   # "name TYPE"
    runs: list[list[str]]                   # per run, one value per property
    progress_properties: list[str] = field(default_factory=list)
    progress: list[list[list[str]]] = field(default_factory=list)   # per run, per sample, values

    def property_names(self) -> list[str]:
        return [p.rsplit(" ", 1)[0] for p in self.properties]


@dataclass
class BenchmarkLog:
    header: list[str]                       # every line up to and including "N planners"
    planners: list[PlannerBlock]

    def block(self, name: str) -> PlannerBlock:
        for b in self.planners:
            if b.name == name:
                return b
        raise OmplLqrError(f"benchmark log has no planner {name!r} (have {[b.name for b in self.planners]})")


def _count(line: str, what: str) -> int:
    parts = line.split()
    if not parts or not line.rstrip().endswith(what):
        raise OmplLqrError(f"benchmark log: expected '<n> {what}', got {line!r}")
    return int(parts[0])


def read_log(path: Path) -> BenchmarkLog:
    lines = Path(path).read_text().splitlines()
    try:
        k = next(i for i, line in enumerate(lines) if line.endswith(" planners") and line.split()[0].isdigit())
    except StopIteration:
        raise OmplLqrError(f"{path}: not an OMPL benchmark log (no '<n> planners' line)") from None
    header, pos = lines[:k + 1], k + 1
    blocks = []
    for _ in range(int(lines[k].split()[0])):
        name = lines[pos]
        n = _count(lines[pos + 1], "common properties")
        common = lines[pos + 2:pos + 2 + n]
        pos += 2 + n
        n = _count(lines[pos], "properties for each run")
        props = lines[pos + 1:pos + 1 + n]
        pos += 1 + n
        n = _count(lines[pos], "runs")
        runs = [_fields(line, "; ") for line in lines[pos + 1:pos + 1 + n]]
        pos += 1 + n
        block = PlannerBlock(name, common, props, runs)
        if lines[pos].strip() != ".":
            q = _count(lines[pos], "progress properties for each run")
            block.progress_properties = lines[pos + 1:pos + 1 + q]
            pos += 1 + q
            n = _count(lines[pos], "runs")
            block.progress = [[_fields(s, ",") for s in _fields(line, ";")] for line in lines[pos + 1:pos + 1 + n]]
            pos += 1 + n
        if lines[pos].strip() != ".":
            raise OmplLqrError(f"{path}: planner block {name!r} does not end with '.'")
        pos += 1
        blocks.append(block)
    return BenchmarkLog(header, blocks)


def _fields(line: str, sep: str) -> list[str]:
    """Values of a line where every value is followed by ``sep`` (OMPL writes a trailing one)."""
    parts = line.split(sep)
    return parts[:-1] if parts and parts[-1].strip() == "" else parts


def write_log(log: BenchmarkLog, path: Path) -> Path:
    out = list(log.header)
    for b in log.planners:
        out += [b.name, f"{len(b.common)} common properties", *b.common,
                f"{len(b.properties)} properties for each run", *b.properties, f"{len(b.runs)} runs"]
        out += ["".join(f"{v}; " for v in run) for run in b.runs]
        if b.progress_properties:
            out += [f"{len(b.progress_properties)} progress properties for each run", *b.progress_properties,
                    f"{len(b.progress)} runs"]
            out += ["".join(",".join(sample) + ",;" for sample in run) for run in b.progress]
        out.append(".")
    with atomic_path(path) as tmp:
        Path(tmp).write_text("\n".join(out) + "\n")
    return Path(path)


def format_value(value) -> str:
    """A value as the log writes it; missing or non-finite -> ``nan`` (NULL in the database)."""
    if value is None:
        return "nan"
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, int):
        return str(value)
    v = float(value)
    return repr(v) if math.isfinite(v) else "nan"


def add_run_attributes(block: PlannerBlock, columns: list[tuple[str, str]], rows: list[dict]) -> None:
    """Append run properties ``columns`` [(name, SQL type)] with one ``rows[k][name]`` per run
    (properties the block already has keep their values)."""
    if len(rows) != len(block.runs):
        raise OmplLqrError(f"{block.name}: {len(rows)} rows of attributes for {len(block.runs)} runs")
    have = set(block.property_names())
    new = [(n, t) for n, t in columns if n not in have]
    block.properties += [f"{n} {t}" for n, t in new]
    for run, row in zip(block.runs, rows):
        run += [format_value(row.get(n)) for n, _ in new]


def add_progress(block: PlannerBlock, columns: list[tuple[str, str]], samples: list[list[dict]]) -> None:
    """Progress rows (one list of samples per run, each a dict over ``columns``; ``time`` among
    them) for a planner whose block has none."""
    if block.progress_properties:
        raise OmplLqrError(f"{block.name} already has progress properties")
    if len(samples) != len(block.runs):
        raise OmplLqrError(f"{block.name}: progress of {len(samples)} runs for {len(block.runs)} runs")
    block.progress_properties = [f"{n} {t}" for n, t in columns]
    block.progress = [[[format_value(s.get(n)) for n, _ in columns] for s in run] for run in samples]


def add_settings(block: PlannerBlock, settings: dict) -> None:
    """The planner's parameters as ``name = value`` common properties (Planner Arena's settings)."""
    have = {c.split(" = ")[0] for c in block.common}
    block.common += [f"{k} = {v}" for k, v in sorted(settings.items()) if k not in have]


def merge_logs(parts: list[Path], path: Path) -> Path:
    """One log at ``path`` from the one-experiment logs ``parts`` (the runs of one experiment and
    planner, each run in its own log, in run order): the first part's header and planner settings,
    every part's runs and progress rows in order, the run count and the seconds spent summed. The
    parts must hold the same planners with the same run properties."""
    logs = [read_log(p) for p in parts]
    if not logs:
        raise OmplLqrError(f"{path}: no run logs to merge")
    first = logs[0]
    for part, other in zip(parts[1:], logs[1:]):
        if [(b.name, b.properties, b.progress_properties) for b in other.planners] != \
                [(b.name, b.properties, b.progress_properties) for b in first.planners]:
            raise OmplLqrError(f"{part}: its planners or run properties differ from {parts[0]}'s: cannot merge")
    runs = int(sum(_header_number(log, "runs per planner") for log in logs))
    seconds = sum(_header_number(log, "seconds spent to collect the data") for log in logs)
    header = [_set_number(line, "runs per planner", runs) if line.endswith(" runs per planner") else
              _set_number(line, "seconds spent to collect the data", seconds)
              if line.endswith(" seconds spent to collect the data") else line for line in first.header]
    planners = []
    for i, block in enumerate(first.planners):
        merged = PlannerBlock(block.name, list(block.common), list(block.properties), [],
                              list(block.progress_properties), [])
        for log in logs:
            merged.runs += log.planners[i].runs
            merged.progress += log.planners[i].progress
        planners.append(merged)
    return write_log(BenchmarkLog(header, planners), path)


def _header_number(log: BenchmarkLog, what: str) -> float:
    for line in log.header:
        if line.endswith(" " + what):
            return float(line.split()[0])
    return 0.0


def _set_number(line: str, what: str, value) -> str:
    return f"{value:g} {what}" if isinstance(value, float) else f"{value} {what}"
