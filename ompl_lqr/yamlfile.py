"""Reading the project's YAML files (robots, scenes, scenarios, planner configurations) with one set of
error messages: the file, what was wrong, never a parser traceback."""
from __future__ import annotations

from pathlib import Path

import yaml

from .errors import InputError, SceneError


def read_mapping(path: str | Path, field: str, what: str, error_type: type[InputError] = InputError) -> dict:
    """The top-level mapping of a YAML file; ``error_type(field, path, reason)`` on any problem."""
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise error_type(field, str(path), f"cannot read {what} ({exc.strerror})") from None
    except yaml.YAMLError as exc:
        raise error_type(field, str(path), f"not valid YAML ({exc})") from None
    if not isinstance(doc, dict):
        raise error_type(field, str(path), f"a {what} file must be a YAML mapping")
    return doc


def validation_error(exc, source: str) -> SceneError:
    """The first pydantic ValidationError entry as a SceneError: dotted field path, value, message."""
    errors = exc.errors()
    first = errors[0]
    path = ""
    for part in first["loc"]:
        path += f"[{part}]" if isinstance(part, int) else (f".{part}" if path else str(part))
    more = f"; {len(errors) - 1} more problem(s)" if len(errors) > 1 else ""
    cause = (first.get("ctx") or {}).get("error")
    reason = cause.reason if isinstance(cause, InputError) else first["msg"].removeprefix("Value error, ")
    return SceneError(path or "scene", first.get("input"), f"{reason} (in {source}{more})")
