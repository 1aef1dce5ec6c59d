"""The sweep report: ``report.md`` and ``figures/`` in the sweep's folder, from its results table,
``spec.yaml`` and ``versions.json`` alone (so it can be rebuilt at any time: :func:`write_report`).

Sections: the counts and the success rate (95 % Wilson interval); success per factor level
(table and bar chart); for numeric factors, success against the factor's magnitude and the first
magnitude where success falls below 95 %; the clearance distribution; the controller solve-time
CDF (every control step) with the deadline misses; the placement error against the mass error
(or against the sampled factors when there is none); the failures grouped by message; the spec;
the software versions.
"""
from __future__ import annotations

import json
import platform
import re
import subprocess
from collections import Counter
from importlib import metadata
from pathlib import Path

import numpy as np
import yaml

from ..atomic import write_text
from . import analysis as an
from .results import read_results

PACKAGES = ("ompl-lqr", "numpy", "scipy", "ompl", "pin", "casadi", "alpaqa", "osqp", "pydantic", "ray", "pyarrow")
THRESHOLD = 0.95
NUMBER = re.compile(r"-?\d+(\.\d+)?(e-?\d+)?")


def software_versions() -> dict:
    """Python, the platform, the packages a run depends on, and the git commit of a checkout."""
    out = {"python": platform.python_version(), "platform": platform.platform()}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    try:
        here = Path(__file__).resolve().parent
        out["git_commit"] = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True,
                                           text=True, timeout=5).stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        out["git_commit"] = None
    return out


def write_report(out: str | Path) -> Path | None:
    """Write ``report.md`` (and its figures) for the sweep in ``out``; None when it has no rows."""
    out = Path(out)
    table = read_results(out)
    if table is None:
        return None
    rows = table.to_pydict()
    meta = table.schema.metadata or {}
    factors = json.loads(meta.get(b"ompl_lqr.factors", b"{}"))
    spec = yaml.safe_load((out / "spec.yaml").read_text()) if (out / "spec.yaml").is_file() else {}
    versions = json.loads((out / "versions.json").read_text()) if (out / "versions.json").is_file() else {}
    ok = [s == "ok" for s in rows["status"]]
    for name, kind in list(factors.items()):   # a vector factor (a start error, an impulse) by its length
        if kind == "floats":
            rows[f"norm({name})"] = [None if v is None else float(np.linalg.norm(v)) for v in rows[name]]
            factors[f"norm({name})"] = "float"
    figures = out / "figures"
    text = [f"# Sweep {spec.get('name', out.name)}", ""]
    if spec.get("description"):
        text += [spec["description"], ""]
    text += _overview(rows, ok, spec)
    text += _by_factor(rows, ok, factors, figures)
    text += _severity(rows, ok, factors)
    text += _clearance(rows, figures)
    text += _solve_times(rows, factors, figures, spec)
    text += _placement(rows, ok, factors, figures)
    text += _failures(rows)
    text += ["## Spec", "", "```yaml", yaml.safe_dump(spec, sort_keys=False).rstrip(), "```", "",
             "## Software", "", "| package | version |", "|---|---|"]
    text += [f"| {k} | {v} |" for k, v in versions.items()] + [""]
    return write_text(out / "report.md", "\n".join(text))


def _overview(rows, ok, spec) -> list[str]:
    counts = Counter(rows["status"])
    n = len(ok)
    lo, hi = an.wilson(sum(ok), n)
    walls = np.asarray([w for w in rows["wall_time_s"] if w is not None], float)
    status = ", ".join(f"{counts[s]} {s}" for s in ("ok", "failed", "timeout", "error") if counts[s])
    return [f"{spec.get('kind', 'mission')} runs on `{spec.get('base', '?')}`: **{n} runs** ({status}); "
            f"**success {100 * sum(ok) / n:.1f} %** (95 % interval {100 * lo:.1f}-{100 * hi:.1f} %). "
            f"Run wall time: median {np.median(walls):.1f} s, max {walls.max():.1f} s." if walls.size else "", ""]


def _by_factor(rows, ok, factors, figures) -> list[str]:
    stats = {name: an.success_by(rows[name], ok) for name, kind in factors.items()
             if kind in ("bool", "int", "float", "str")}
    if not stats:
        return []
    from ..viz.sweep_plots import plot_success_by_factor

    plot_success_by_factor(stats, figures / "success_by_factor.png")
    text = ["## Success per factor level", "", "![success per factor](figures/success_by_factor.png)", "",
            "| factor | level | runs | success | 95 % interval |", "|---|---|---|---|---|"]
    for name, levels in stats.items():
        for s in levels:
            lo, hi = s.interval()
            text.append(f"| {name} | {s.label} | {s.runs} | {100 * s.rate:.1f} % | {100 * lo:.1f}-{100 * hi:.1f} % |")
    return text + [""]


def _severity(rows, ok, factors) -> list[str]:
    numeric = [name for name, kind in factors.items() if kind in ("int", "float") and an.is_numeric(rows[name])]
    if not numeric:
        return []
    text = [f"## Where success drops below {100 * THRESHOLD:.0f} %", "",
            "Success against each numeric factor's magnitude |value| (levels, or equal-count bins):", ""]
    for name in numeric:
        stats, first = an.severity_threshold(rows[name], ok, THRESHOLD)
        cells = ", ".join(f"{s.label}: {100 * s.rate:.0f} % of {s.runs}" for s in stats)
        verdict = (f"below {100 * THRESHOLD:.0f} % from |{name}| in {first.label}" if first is not None
                   else f"at or above {100 * THRESHOLD:.0f} % over the whole range")
        text.append(f"- **{name}**: {verdict} ({cells})")
    return text + [""]


def _clearance(rows, figures) -> list[str]:
    bodies = {k: rows[c] for k, c in (("any body", "min_clearance_m"), ("base", "clearance_base_m"),
                                       ("arm", "clearance_arm_m"), ("carried part", "clearance_part_m")) if c in rows}
    values = [v for v in bodies.get("any body", []) if v is not None]
    if not values:
        return []
    from ..viz.sweep_plots import plot_clearance

    plot_clearance(bodies, figures / "clearance.png")
    v = np.asarray(values, float)
    return ["## Clearance", "", "![clearance](figures/clearance.png)", "",
            f"Smallest clearance per run: min {v.min():.4f} m, 5th percentile {np.percentile(v, 5):.4f} m, "
            f"median {np.median(v):.4f} m, max {v.max():.4f} m; {int(np.count_nonzero(v < 0))} of {v.size} runs "
            "below 0.", ""]


def _solve_times(rows, factors, figures, spec) -> list[str]:
    if "mpc_solve_times_ms" not in rows:
        return []
    group = "controller" if "controller" in factors else None
    times: dict = {}
    for i, steps in enumerate(rows["mpc_solve_times_ms"]):
        if steps:
            times.setdefault(str(rows[group][i]) if group else "every run", []).extend(steps)
    if not times:
        return []
    from ..viz.sweep_plots import plot_solve_time_cdf

    period = _control_period(figures.parent)
    plot_solve_time_cdf(times, period, figures / "solve_time_cdf.png")
    text = ["## Controller solve times", "", "![solve-time CDF](figures/solve_time_cdf.png)", "",
            "| group | steps | median [ms] | p95 [ms] | p99 [ms] | max [ms] | over the period |", "|---|---|---|---|---|---|---|"]
    for label, values in times.items():
        a = np.asarray(values, float)
        over = f"{int(np.count_nonzero(a > period))}" if period else "-"
        text.append(f"| {label} | {a.size} | {np.median(a):.2f} | {np.percentile(a, 95):.2f} | "
                    f"{np.percentile(a, 99):.2f} | {a.max():.2f} | {over} |")
    return text + [""]


def _control_period(out: Path) -> float | None:
    """The base scenario's control period [ms] (from ``base.yaml``), None without one."""
    try:
        base = yaml.safe_load((out / "base.yaml").read_text())
        return 1e3 * float(base["controller"]["dt"])
    except (OSError, KeyError, TypeError, ValueError, yaml.YAMLError):
        return None


def _placement(rows, ok, factors, figures) -> list[str]:
    if "max_placement_error_m" not in rows:
        return []
    numeric = [n for n, kind in factors.items() if kind in ("int", "float") and an.is_numeric(rows[n])]
    against = ["mass_error"] if "mass_error" in numeric else numeric[:3]
    from ..viz.sweep_plots import plot_metric_vs_factor

    text = []
    for name in against:
        pairs = [(x, y, o) for x, y, o in zip(rows[name], rows["max_placement_error_m"], ok) if y is not None]
        if not pairs:
            continue
        x, y, o = zip(*pairs)
        path = plot_metric_vs_factor(x, y, o, name, "max placement error [m]", figures / f"placement_vs_{name}.png")
        text += [f"![placement error vs {name}](figures/{path.name})", ""]
    return (["## Placement error", ""] + text) if text else []


def _failures(rows) -> list[str]:
    """Messages grouped with their numbers masked (``clearance -0.030 m`` and ``-0.041 m`` are one
    kind of failure), each with a count, an example and the status."""
    kinds: Counter = Counter()
    example: dict = {}
    for status, message in zip(rows["status"], rows["message"]):
        if status != "ok":
            key = (status, NUMBER.sub("#", message or "(no message)"))
            kinds[key] += 1
            example.setdefault(key, message or "(no message)")
    if not kinds:
        return []
    text = ["## Runs that did not succeed (grouped by message)", "", "| runs | status | example |", "|---|---|---|"]
    text += [f"| {n} | {status} | {example[(status, key)].replace('|', '/')} |"
             for (status, key), n in kinds.most_common(15)]
    return text + [""]
