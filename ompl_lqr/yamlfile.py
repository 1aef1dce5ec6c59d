"""Reading the project's YAML files (robots, scenes, scenarios, planner configurations) with one set of
error messages: the file, what was wrong, never a parser traceback.

Every file goes through :func:`load_yaml`, which bounds the work a hostile or broken file can cause
before anything is built from it: at most :data:`MAX_BYTES` bytes, at most :data:`MAX_NODES` nodes
once aliases are expanded (a "billion laughs" alias bomb is refused, not expanded), no recursive
aliases, and no duplicated mapping key (PyYAML would silently keep the last one; the error names
the key and its line).
"""
from __future__ import annotations

from pathlib import Path

import yaml

from .errors import InputError, SceneError

MAX_BYTES = 2**20     # 1 MiB: the shipped files are a few kB (a 1000-part scenario is ~50 kB)
MAX_NODES = 100_000   # YAML nodes after alias expansion (1 MiB of flow lists is ~100k nodes)
_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)   # libyaml's parser when PyYAML was built with it


def load_yaml(path: str | Path, field: str, what: str, error_type: type[InputError] = InputError):
    """The parsed document of ``path`` (any YAML value) within the module's bounds;
    ``error_type(field, path, reason)`` on any problem."""
    path = Path(path)

    def fail(reason: str):
        return error_type(field, str(path), reason)

    try:
        size = path.stat().st_size
        if size > MAX_BYTES and not path.is_dir():
            raise fail(f"{what} file has {size} bytes, more than the {MAX_BYTES} allowed")
        text = path.read_bytes().decode("utf-8")
    except OSError as exc:
        raise fail(f"cannot read {what} ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise fail(f"{what} file is not UTF-8 text (byte {exc.start})") from None
    loader = _LOADER(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _check_node(node, fail)
        return loader.construct_document(node)
    except yaml.YAMLError as exc:
        raise fail(f"not valid YAML ({_yaml_problem(exc)})") from None
    except RecursionError:
        raise fail("YAML nested too deeply") from None
    finally:
        loader.dispose()


def read_mapping(path: str | Path, field: str, what: str, error_type: type[InputError] = InputError) -> dict:
    """The top-level mapping of a YAML file (:func:`load_yaml`); ``error_type(field, path, reason)``
    on any problem."""
    doc = load_yaml(path, field, what, error_type)
    if not isinstance(doc, dict):
        raise error_type(field, str(path), f"a {what} file must be a YAML mapping (got {type(doc).__name__})")
    return doc


def _check_node(root: yaml.Node, fail) -> None:
    """Refuse duplicate keys, recursive aliases and more than MAX_NODES expanded nodes. An alias is
    the same node object as its anchor, so sizes are memoised per node: the count is that of the
    expanded document, computed in time linear in the file."""
    sizes: dict[int, int] = {}
    active: set[int] = set()

    def size(node: yaml.Node) -> int:
        key = id(node)
        if key in sizes:
            return sizes[key]
        if key in active:
            raise fail(f"recursive alias at line {node.start_mark.line + 1}")
        active.add(key)
        total = 1
        if isinstance(node, yaml.MappingNode):
            seen: dict = {}
            for k, v in node.value:
                if isinstance(k, yaml.ScalarNode):
                    if k.value in seen and k.tag != "tag:yaml.org,2002:merge":
                        raise fail(f"duplicate key {k.value!r} at line {k.start_mark.line + 1} "
                                   f"(first at line {seen[k.value]})")
                    seen[k.value] = k.start_mark.line + 1
                total += size(k) + size(v)
                if total > MAX_NODES:
                    break
        elif isinstance(node, yaml.SequenceNode):
            for item in node.value:
                total += size(item)
                if total > MAX_NODES:
                    break
        active.discard(key)
        if total > MAX_NODES:
            raise fail(f"more than {MAX_NODES} YAML nodes once aliases are expanded (too large, or an alias bomb)")
        sizes[key] = total
        return total

    size(root)


def _yaml_problem(exc: yaml.YAMLError) -> str:
    """PyYAML's message on one line: the problem and where, without the quoted source snippet."""
    problem = getattr(exc, "problem", None)
    mark = getattr(exc, "problem_mark", None)
    if problem is None:
        return " ".join(str(exc).split())[:200]
    where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
    return f"{problem}{where}"


def roundtrip(doc):
    """``doc`` as YAML writes and reads it back (tuples become lists, and so on)."""
    return yaml.safe_load(yaml.safe_dump(doc, sort_keys=False))


def as_schema_reads(doc, load):
    """A stored document as today's schema reads it: ``load(doc).to_dict()``, YAML round-tripped, so
    that a field added since with its default is no change (a changed value still is). A document
    the schema refuses (or not a mapping) comes back marked, unequal to any document it accepts."""
    if not isinstance(doc, dict):
        return {"not a mapping": doc}
    try:
        return roundtrip(load(doc).to_dict())
    except InputError:
        return {"refused by today's schema": doc}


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
