"""Who owns a mission's output folder, and whether the run in it is alive, finished or dead.

A running mission writes ``summary.json`` with ``"status": "running"`` and a ``run`` record (process
id, host, start and last-update times: the heartbeat, refreshed after every leg). Nothing can
update the file when the process is killed (SIGKILL, power loss), so readers do not take
"running" at its word: :func:`effective_status` says ``"stopped"`` when the recorded process is no
longer alive on this host (``running`` only while it is), and every other status is final
(``complete``, ``failed``, ``interrupted``).

Before a run starts, :func:`prepare` refuses a folder a live run is writing, removes the hidden
temporary files a killed write left behind (:func:`ompl_lqr.atomic.remove_stale_temps`), and
either removes the earlier run's outputs (a fresh start: no stale legs beside the new index) or,
for ``--resume``, returns the earlier summary for :mod:`.resume`.
"""
from __future__ import annotations

import json
import os
import shutil
import socket
import time
import uuid
from pathlib import Path

from ..atomic import remove_stale_temps
from ..errors import InputError

FINAL = ("complete", "failed", "interrupted")
# what a mission writes into its folder (nothing else is ever removed)
RUN_OUTPUTS = ("legs", "figures", "summary.json", "summary.md", "summary.csv", "index.json", "report.md",
               "replay.html", "scenario.yaml")


_LIVE: set[str] = set()   # tokens of the runs in progress in this process


def start_run() -> dict:
    """The ``run`` entry of a new run's summary: process id, host, a token, start time and the
    heartbeat ``updated_at`` (:func:`beat`)."""
    token = uuid.uuid4().hex
    _LIVE.add(token)
    now = time.time()
    return {"pid": os.getpid(), "host": socket.gethostname(), "token": token, "started_at": now, "updated_at": now,
            "process_start": _process_start(os.getpid())}


def beat(run: dict) -> None:
    run["updated_at"] = time.time()


def finish_run(run: dict) -> None:
    """The run is over (whatever its status): this process no longer counts it as live."""
    _LIVE.discard(run.get("token"))
    run["finished_at"] = time.time()


def process_alive(pid: int) -> bool:
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except PermissionError:       # alive, owned by someone else
        return True
    except (OverflowError, ValueError, TypeError):
        return False
    return True


def effective_status(summary: dict) -> str:
    """The true status of the run that wrote ``summary`` (see the module doc)."""
    status = summary.get("status", "unknown")
    if status != "running":
        return status
    run = summary.get("run") or {}
    if run.get("host") not in (None, socket.gethostname()):
        return "running"          # another machine's process: cannot tell from here
    if run.get("pid") == os.getpid():       # this process: live only while its run() is
        return "running" if run.get("token") in _LIVE else "stopped"
    if run.get("pid") is None or not process_alive(run["pid"]):
        return "stopped"
    started = run.get("process_start")
    if started is not None and _process_start(run["pid"]) not in (None, started):
        return "stopped"                   # the id was reused by a newer process
    return "running"


def _process_start(pid: int) -> int | None:
    """The process's start time in clock ticks after boot (Linux ``/proc``; None elsewhere)."""
    try:
        text = Path(f"/proc/{int(pid)}/stat").read_text()
        return int(text[text.rindex(")") + 2:].split()[19])
    except (OSError, ValueError, IndexError):
        return None


def read_summary(out_dir: str | Path) -> dict | None:
    """The folder's ``summary.json`` with ``effective_status`` added (None when there is none or
    it does not parse: a run killed before its first summary)."""
    path = Path(out_dir) / "summary.json"
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(doc, dict):
        return None
    doc["effective_status"] = effective_status(doc)
    return doc


def describe(out_dir: str | Path) -> str:
    """One line on the run in ``out_dir`` (``ompl-lqr assemble --status``)."""
    doc = read_summary(out_dir)
    if doc is None:
        return f"{out_dir}: no mission summary"
    status, run = doc["effective_status"], doc.get("run") or {}
    placed = f"{doc.get('parts_placed', 0)}/{doc.get('parts_planned', '?')} parts placed, {len(doc.get('legs', []))} legs"
    if status == "stopped":
        return (f"{out_dir}: stopped before finishing (process {run.get('pid')} is gone; last update "
                f"{_ago(run.get('updated_at'))}); {placed}; rerun with --resume to continue")
    reason = f" ({doc['reason']})" if doc.get("reason") else ""
    return f"{out_dir}: {status}{reason}; {placed}"


def prepare(out_dir: str | Path, resume: bool) -> dict | None:
    """Make ``out_dir`` ready for a run (see the module doc); returns the earlier summary when
    resuming (None: nothing to resume, the run starts fresh)."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError("--out", str(out), "exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    previous = read_summary(out)
    if previous is not None and previous["effective_status"] == "running":
        run = previous.get("run") or {}
        raise InputError("--out", str(out), f"another mission (process {run.get('pid')} on {run.get('host')}) "
                         "is writing there; choose another folder or stop it")
    remove_stale_temps(out)
    if resume and previous is not None:
        return previous
    for name in RUN_OUTPUTS:
        path = out / name
        if path.is_dir():
            shutil.rmtree(path)
        elif path.exists():
            path.unlink()
    return None


def _ago(stamp) -> str:
    if stamp is None:
        return "unknown"
    return f"{max(time.time() - float(stamp), 0.0):.0f} s ago"
