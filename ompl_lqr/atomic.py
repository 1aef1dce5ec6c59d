"""Write results atomically: a reader never sees a half-written file, a crash never loses the old one."""
from __future__ import annotations

import json
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path

from .errors import OutputError


TEMP_MARK = ".tmp-"   # temporary files are ".<name>.tmp-<random><suffix>" (recognisable after a crash)


@contextmanager
def atomic_path(path: str | Path):
    """Yield a temporary path next to ``path``; rename it over ``path`` only if the block succeeds
    (on any error, a full disk included, the temporary file is removed). A process killed inside
    the block leaves the temporary file: :func:`remove_stale_temps` clears it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}{TEMP_MARK}", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; results should read like any written file
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    except OSError as exc:   # full disk, read-only, ...: a typed one-line error naming the file
        Path(tmp).unlink(missing_ok=True)
        raise OutputError("output file", str(path), f"cannot write it ({exc.strerror or exc})") from exc
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def remove_stale_temps(folder: str | Path) -> list[Path]:
    """Delete the temporary files of :func:`atomic_path` under ``folder`` (left by a killed process;
    call it only when no other process writes there). Returns what was removed."""
    removed = []
    for tmp in Path(folder).rglob(f".*{TEMP_MARK}*"):
        if tmp.is_file():
            tmp.unlink(missing_ok=True)
            removed.append(tmp)
    return removed


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_text(path: str | Path, text: str) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def write_json(path: str | Path, obj) -> Path:
    return write_text(path, json.dumps(obj, indent=2, sort_keys=True, default=_jsonable) + "\n")


def _jsonable(obj):
    import numpy as np

    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")
