"""Output folders: checked before the work starts, so a run never plans for minutes and then fails
to write (docs/errors.md)."""
from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

from .errors import OutputError

MIN_FREE_BYTES = 16 * 2**20   # a run writes a few MB (trajectories, figures, a replay)


def check_output_dir(path: str | Path, field: str = "--out") -> Path:
    """``path`` as a Path if it is (or can be created as) a writable folder with some free space,
    else :class:`~ompl_lqr.errors.OutputError`. Nothing is created: the probe file is written in
    the deepest folder that exists and removed at once."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputError(field, str(path), "is an existing file, not a folder")
    existing = path
    while not existing.exists():
        if existing.parent == existing:
            break
        existing = existing.parent
    if not existing.is_dir():
        raise OutputError(field, str(path), f"{existing} is a file, so the folder cannot be created")
    try:
        fd, probe = tempfile.mkstemp(prefix=".ompl-lqr-write-test-", dir=existing)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise OutputError(field, str(path), f"cannot write in {existing} ({exc.strerror or exc})") from None
    free = shutil.disk_usage(existing).free
    if free < MIN_FREE_BYTES:
        raise OutputError(field, str(path), f"only {free / 2**20:.1f} MiB free on the disk of {existing} "
                                            f"(a run needs about {MIN_FREE_BYTES // 2**20} MiB)")
    return path
