"""The results table: one row per run, in Parquet (pyarrow), written as runs finish.

Each finished run is written at once as its own small file, ``results.parts/run_NNNNNN.parquet``
(atomically: a killed sweep keeps every row it had, never a torn one). :meth:`ResultsTable.compact`
(at the end of a sweep, or of an interrupted one) merges them into ``results.parquet`` sorted by
run; :func:`read_results` reads both, a part replacing the compacted row of the same run (a re-run).
The schema is fixed before the first run: the common and metric columns (:mod:`.metrics`) and the
factor columns, typed from every run's value (numbers, text, lists of numbers; anything else,
e.g. a mapping, as JSON text); the schema's metadata names the factor and timing columns.
"""
from __future__ import annotations

import json
from pathlib import Path

from ..atomic import atomic_path
from ..errors import OmplLqrError
from . import metrics as mx

RESULTS = "results.parquet"
PARTS = "results.parts"
_ARROW = {"bool": "bool_", "int": "int64", "float": "float64", "str": "string"}


def _pa():
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise OmplLqrError("pyarrow is not installed (a dependency of ompl-lqr: pip install 'pyarrow>=14')") from None
    return pa, pq


def value_type(values) -> str:
    """The column type of a factor's values: bool, int, float, floats, str or json."""
    values = [v for v in values if v is not None]
    if values and all(isinstance(v, bool) for v in values):
        return "bool"
    if values and all(isinstance(v, int) and not isinstance(v, bool) for v in values):
        return "int"
    if values and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        return "float"
    if values and all(isinstance(v, str) for v in values):
        return "str"
    if values and all(isinstance(v, list) and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)
                      for v in values):
        return "floats"
    return "json"


def schema(kind: str, factor_types: dict[str, str], metrics: list[str] | None = None, timing_extra=()):
    """The table's pyarrow schema: run, seed, the factors, then the other common and metric columns
    (``metrics``: the ones to keep, default all)."""
    pa, _ = _pa()

    def arrow(t: str):
        if t == "floats":
            return pa.list_(pa.float64())
        return pa.string() if t == "json" else getattr(pa, _ARROW[t])()

    keep = set(mx.metric_names(kind) if metrics is None else metrics)
    common = {c.name: c for c in mx.COMMON}
    fields = [pa.field("run", pa.int64()), pa.field("seed", pa.int64())]
    fields += [pa.field(k, arrow(t)) for k, t in factor_types.items()]
    fields += [pa.field(c.name, arrow(c.type)) for c in mx.COMMON if c.name not in ("run", "seed")]
    fields += [pa.field(c.name, arrow(c.type)) for c in mx.METRICS[kind] if c.name in keep and c.name not in common]
    meta = {"ompl_lqr.kind": kind, "ompl_lqr.factors": json.dumps(factor_types),
            "ompl_lqr.timing": json.dumps(sorted(mx.timing_columns(kind) | set(timing_extra)))}
    return pa.schema(fields, metadata=meta)


class ResultsTable:
    """The results of the sweep in ``out`` (see the module doc)."""

    def __init__(self, out: str | Path, table_schema):
        self.out = Path(out)
        self.schema = table_schema
        self.factor_types = json.loads(table_schema.metadata[b"ompl_lqr.factors"])

    @property
    def parts(self) -> Path:
        return self.out / PARTS

    def finished(self) -> dict[int, str]:
        """run index -> status of every run with a row."""
        table = read_results(self.out)
        if table is None:
            return {}
        return dict(zip(table.column("run").to_pylist(), table.column("status").to_pylist()))

    def add(self, row: dict) -> Path:
        """Write ``row`` (a run's) as its own part file, atomically."""
        pa, pq = _pa()
        record = {}
        for f in self.schema:
            value = row.get(f.name)
            if self.factor_types.get(f.name) == "json" and value is not None:
                value = json.dumps(value, sort_keys=True)
            record[f.name] = [value]
        table = pa.Table.from_pydict(record, schema=self.schema)
        path = self.parts / f"run_{int(row['run']):06d}.parquet"
        with atomic_path(path) as tmp:
            pq.write_table(table, tmp)
        return path

    def compact(self) -> Path | None:
        """Merge every part into ``results.parquet`` (sorted by run) and remove the parts."""
        _, pq = _pa()
        table = read_results(self.out)
        if table is None:
            return None
        path = self.out / RESULTS
        with atomic_path(path) as tmp:
            pq.write_table(table.cast(self.schema), tmp)
        for part in self.parts.glob("run_*.parquet"):
            part.unlink(missing_ok=True)
        return path


def read_results(out: str | Path):
    """The sweep's table in ``out`` (``results.parquet`` and any parts), one row per run sorted by
    run; None when there is no row yet."""
    pa, pq = _pa()
    out = Path(out)
    tables = []
    if (out / RESULTS).is_file():
        tables.append(pq.read_table(out / RESULTS))
    parts = sorted((out / PARTS).glob("run_*.parquet")) if (out / PARTS).is_dir() else []
    tables += [pq.read_table(p) for p in parts]
    if not tables:
        return None
    table = pa.concat_tables(tables, promote_options="permissive") if len(tables) > 1 else tables[0]
    runs = table.column("run").to_pylist()
    last = {run: i for i, run in enumerate(runs)}          # a part (later) replaces the compacted row
    keep = sorted(last.values(), key=lambda i: runs[i])
    return table.take(keep).replace_schema_metadata(tables[-1].schema.metadata)
