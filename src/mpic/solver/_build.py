"""Build (or load from the on-disk cache) the compiled MPC step of one problem.

How the problem's functions reach compiled code
-----------------------------------------------
Neither closures nor first-class function arguments survive numba's on-disk cache across
processes: both key the cache on the dispatcher objects, which get a new identity in every
process (numba issues #2956, #6972), so every start would recompile (≈ 5-10 s). Instead the
kernel template ``_kernels_template.py`` is copied to ``<cache dir>/kernels_<hash>.py`` and
imported as a fresh module whose globals are the problem's dispatchers and dimensions
(``current_build()`` hands them over during the import). numba links globals statically, so
``cache=True`` works as for any module: the first build compiles (reported by the benchmark),
later processes load machine code in a fraction of a second.

``<hash>`` covers the template's text, the integrator, the dimensions (except the state's, a
run-time value of the step), numba's version and the
byte code and constants of every problem function and of the jitted functions they call
(found through their globals and the attributes of modules they use, recursively), and the
numeric constants and arrays they read as globals. A change in code outside that reach (e.g. a
non-jitted constant module global read by a kernel) is not detected: call
:func:`clear_cache` or set ``MPIC_CACHE_DIR``.

The cache directory is ``$MPIC_CACHE_DIR`` if set, else ``~/.cache/mpic/solver``.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import shutil
import sys
import tempfile
from pathlib import Path
from types import ModuleType

import numba as nb
import numpy as np

from mpic import _cache
from mpic.solver.options import Integrator
from mpic.solver.problem import FUNCTION_NAMES, Problem

__all__ = ["cache_dir", "clear_cache", "current_build", "build_key", "is_cached", "load_kernels",
           "TABLEAUS"]

# Butcher tableaus (A, b, c) of the explicit schemes, plus the parameter row used by each stage
# (offset 0: the row of t_i; 1: the row of t_{i+1}; stages at c = 1/2 use t_i's row).
TABLEAUS: dict[Integrator, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {
    Integrator.EULER: (np.zeros((1, 1)), np.array([1.0]), np.array([0.0]), np.array([0])),
    Integrator.HEUN: (np.array([[0.0, 0.0], [1.0, 0.0]]), np.array([0.5, 0.5]),
                      np.array([0.0, 1.0]), np.array([0, 1])),
    Integrator.RK4: (np.array([[0.0, 0.0, 0.0, 0.0], [0.5, 0.0, 0.0, 0.0],
                               [0.0, 0.5, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]]),
                     np.array([1.0, 2.0, 2.0, 1.0]) / 6.0, np.array([0.0, 0.5, 0.5, 1.0]),
                     np.array([0, 0, 0, 1])),
}

_TEMPLATE = Path(__file__).with_name("_kernels_template.py")
_BUILDING: list[tuple[Problem, tuple]] = []
_LOADED: dict[str, ModuleType] = {}


def current_build() -> tuple[Problem, tuple]:
    """The (problem, tableau) being compiled; only valid while a kernel module is imported."""
    if not _BUILDING:
        raise RuntimeError("mpic.solver._kernels_template is loaded by load_kernels() only")
    return _BUILDING[-1]


def cache_dir() -> Path:
    """Directory of the generated kernel modules and numba's cache files."""
    return _cache.cache_dir()


def clear_cache() -> None:
    """Delete every generated kernel module and its numba cache."""
    shutil.rmtree(cache_dir(), ignore_errors=True)


def _hash_code(h, code, seen: set) -> None:
    h.update(code.co_code)
    h.update(repr(code.co_names).encode())
    for c in code.co_consts:
        if hasattr(c, "co_code"):
            _hash_code(h, c, seen)
        else:
            h.update(repr(c).encode())


def _hash_function(h, disp, seen: set) -> None:
    py = getattr(disp, "py_func", None)
    if py is None or id(py) in seen:
        return
    seen.add(id(py))
    h.update(f"{py.__module__}.{py.__qualname__}".encode())
    # decorator options (fastmath, inline, _nrt, ...) change the compiled code too
    h.update(repr(sorted(getattr(disp, "targetoptions", {}).items())).encode())
    _hash_code(h, py.__code__, seen)
    names = py.__code__.co_names
    modules = [py.__globals__[n] for n in names if isinstance(py.__globals__.get(n), ModuleType)]
    for name in names:
        obj = py.__globals__.get(name)
        if obj is None:  # maybe an attribute of an imported module (``kin.jacobian``)
            obj = next((getattr(m, name) for m in modules if hasattr(m, name)), None)
        if hasattr(obj, "py_func"):
            _hash_function(h, obj, seen)
        elif isinstance(obj, int | float | str | bool):
            h.update(f"{name}={obj!r}".encode())
        elif isinstance(obj, np.ndarray):
            h.update(name.encode())
            h.update(obj.tobytes())


def build_key(problem: Problem, integrator: Integrator) -> str:
    """Hash identifying the compiled step of ``problem`` with ``integrator``."""
    h = hashlib.sha256()
    h.update(_TEMPLATE.read_bytes())
    h.update(Path(__file__).with_name("_layout.py").read_bytes())
    h.update(f"numba={nb.__version__};numpy={np.__version__};{integrator.name}".encode())
    # nx is a run-time value of the compiled step (the template reads it from x_k's length)
    h.update(repr(sorted((k, v) for k, v in problem.dims.items() if k != "nx")).encode())
    seen: set = set()
    for name in FUNCTION_NAMES:
        h.update(name.encode())
        _hash_function(h, getattr(problem, name), seen)
    return h.hexdigest()[:20]


def is_cached(key: str) -> bool:
    """Whether the compiled step of kernel ``key`` (:func:`build_key`) is in numba's disk cache,
    i.e. a new process loads it (about a second) instead of compiling it (tens of seconds)."""
    return any((cache_dir() / "__pycache__").glob(f"kernels_{key}.step-*.nbc"))


def load_kernels(problem: Problem, integrator: Integrator) -> ModuleType:
    """The kernel module (``step``, ``reset``) of ``problem``: loaded, cached or built."""
    key = build_key(problem, integrator)
    mod = _LOADED.get(key)
    if mod is not None:
        return mod
    directory = cache_dir()
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"kernels_{key}.py"
    if not path.exists():
        fd, tmp = tempfile.mkstemp(dir=directory, suffix=".tmp")
        with os.fdopen(fd, "wb") as fh:
            fh.write(_TEMPLATE.read_bytes())
        os.replace(tmp, path)
    name = f"mpic_solver_kernels_{key}"
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    _BUILDING.append((problem, TABLEAUS[integrator]))
    try:
        spec.loader.exec_module(mod)
    finally:
        _BUILDING.pop()
    _LOADED[key] = mod
    return mod
