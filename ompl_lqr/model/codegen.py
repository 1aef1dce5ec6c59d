"""Compile CasADi Functions to C, cache the shared library on disk, load it with ``casadi.external``.

The cache folder is ``$OMPL_LQR_CACHE`` or ``~/.cache/ompl-lqr/codegen``; each library sits in a
sub-folder named by a hash of its generated C source, the compiler and the flags, so a changed
model (geometry, payload, step length) builds a new library and an unchanged one loads instantly.
Builds go to a temporary name and are renamed into place, so concurrent processes never load a
half-written library.

Optimisation defaults to ``-O1``: a large CasADi derivative library took 327 s to build at -O3
against 52 s at -O1 (measured when the NMPC was first built; docs/symbolic.md). Measured here
(astrobee_arm, 2 shared cores): the RK4 step and its Jacobians (``SymbolicModel.compiled_rk4``,
11k lines / 245 kB of C) compile in 1.3-1.6 s at -O1 (0.7 s -O0, 2.9 s -O2, 2.1 s -O3
-march=native) and ``f`` alone in 0.2 s; a cached library loads in 35 ms. -O1 runs the step 3.7x
faster than -O0 and within 5 % of -O3 (Jacobians: -O3 is 30 % faster, 22 against 32 us).

Without a compiler, or when compiling or loading fails, the interpreted Functions are returned
(with a warning on the ``ompl_lqr.codegen`` logger), so callers never need a second code path.
"""
from __future__ import annotations

import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Sequence

import casadi as ca

log = logging.getLogger("ompl_lqr.codegen")

CACHE_ENV = "OMPL_LQR_CACHE"
DEFAULT_FLAGS = ("-O1",)


def cache_root(cache_dir: str | Path | None = None) -> Path:
    """The cache folder: ``cache_dir``, else ``$OMPL_LQR_CACHE``, else ``~/.cache/ompl-lqr/codegen``."""
    if cache_dir is not None:
        return Path(cache_dir)
    env = os.environ.get(CACHE_ENV)
    return Path(env) if env else Path.home() / ".cache" / "ompl-lqr" / "codegen"


def find_compiler() -> str | None:
    """gcc, else cc, on the PATH (None if neither)."""
    return shutil.which("gcc") or shutil.which("cc")


def generate_source(functions: Sequence[ca.Function]) -> str:
    """The C source of ``functions`` (and everything they call) as one translation unit."""
    gen = ca.CodeGenerator("generated.c", {"with_header": False})
    for fun in functions:
        gen.add(fun)
    return gen.dump()


def compile_functions(functions: Sequence[ca.Function], *, name: str = "ompl_lqr_functions",
                      cache_dir: str | Path | None = None, flags: Sequence[str] = DEFAULT_FLAGS,
                      compiler: str | None = None) -> list[ca.Function]:
    """Compiled twins of ``functions`` (same names, inputs and outputs), or the originals on failure.

    ``name`` names the library file, ``compiler`` overrides :func:`find_compiler`.
    """
    functions = list(functions)
    compiler = compiler or find_compiler()
    if compiler is None:
        log.warning("no C compiler (gcc or cc) found: using interpreted CasADi functions for %s", name)
        return functions
    source = generate_source(functions)
    library = _library_path(source, name, compiler, tuple(flags), cache_root(cache_dir))
    try:
        if not library.is_file():
            _build(source, library, compiler, tuple(flags))
        return [ca.external(fun.name(), str(library)) for fun in functions]
    except (OSError, subprocess.CalledProcessError, RuntimeError) as exc:
        log.warning("compiling %s failed (%s): using interpreted CasADi functions", name,
                    _first_line(exc))
        return functions


def is_compiled(fun: ca.Function) -> bool:
    """True for a Function loaded from a shared library (what :func:`compile_functions` returns)."""
    return fun.is_a("External")


def _library_path(source: str, name: str, compiler: str, flags: tuple[str, ...], root: Path) -> Path:
    key = hashlib.sha256("\n".join([ca.__version__, compiler, " ".join(flags), source]).encode()).hexdigest()
    return root / key[:20] / f"lib{name}.so"


def _build(source: str, library: Path, compiler: str, flags: tuple[str, ...]) -> None:
    folder = library.parent
    folder.mkdir(parents=True, exist_ok=True)
    c_file = folder / f"{library.stem}.c"
    c_file.write_text(source)
    log.info("compiling %s (%d kB of C) with %s %s; this takes a few seconds, once",
             library.name, len(source) // 1000, compiler, " ".join(flags))
    start = time.perf_counter()
    fd, tmp = tempfile.mkstemp(suffix=".so", dir=folder)
    os.close(fd)
    try:
        subprocess.run([compiler, "-shared", "-fPIC", *flags, str(c_file), "-o", tmp, "-lm"],
                       check=True, capture_output=True, text=True)
        os.replace(tmp, library)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    log.info("compiled %s in %.1f s (cached in %s)", library.name, time.perf_counter() - start, folder)


def _first_line(exc: Exception) -> str:
    text = getattr(exc, "stderr", None) or str(exc)
    return text.strip().splitlines()[0] if text.strip() else type(exc).__name__
