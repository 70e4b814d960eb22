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

``<hash>`` (:func:`build_key`) covers the template's text, the integrator, the dimensions
(except the state's, a run-time value of the step), numba's and numpy's versions and, for every
problem function and every jitted function it reaches (through its globals, the attributes of
modules it uses, its closure cells and its defaults, recursively): its byte code and constants,
its decorator options, the values numba freezes into compiled code (numeric and array globals,
closure cells, defaults and keyword defaults) and the source text of every module it reaches
(:func:`mpic._numba_cache.reach_digest`). Two problems made by one factory with different
closure constants therefore get different steps, and an edit of any reached module a new one.

The step links the problem's functions as compiled by their own dispatchers, which may come
from numba's per-function disk cache: that cache is keyed on the reached sources too
(:mod:`mpic._numba_cache`; :func:`load_kernels` re-creates the cache of a function decorated
before :mod:`mpic` was imported), so no stale inner cache is linked in.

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
from types import FunctionType, ModuleType

import numba as nb
import numpy as np

from mpic import _cache, _numba_cache
from mpic.solver.options import Integrator
from mpic.solver.problem import FUNCTION_NAMES, Problem

__all__ = ["cache_dir", "clear_cache", "current_build", "build_key", "is_cached", "load_kernels",
           "STEP_ENTRIES", "TABLEAUS"]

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


def _hash_code(h, code) -> None:
    h.update(code.co_code)
    h.update(repr(code.co_names).encode())
    for c in code.co_consts:
        if hasattr(c, "co_code"):
            _hash_code(h, c)
        else:
            h.update(repr(c).encode())


def _hash_value(h, value, seen: set, found: list | None = None) -> bool:
    """Hash a value numba freezes into compiled code (a closure cell, a default, a global);
    False if it is of no such kind (then it is not hashed)."""
    if hasattr(value, "py_func"):
        _hash_function(h, value, seen, found)
    elif value is None or isinstance(value, int | float | complex | str | bool | bytes):
        h.update(f"{type(value).__name__}:{value!r}".encode())
    elif isinstance(value, np.ndarray):
        h.update(f"ndarray:{value.dtype.str}:{value.shape}".encode())
        h.update(np.ascontiguousarray(value).tobytes())
    elif isinstance(value, np.generic):
        h.update(f"{value.dtype.str}:{value!r}".encode())
    elif isinstance(value, tuple | list):
        h.update(f"{type(value).__name__}:{len(value)}".encode())
        for v in value:
            if not _hash_value(h, v, seen, found):
                h.update(repr(v).encode())
    elif isinstance(value, FunctionType):
        _hash_code(h, value.__code__)  # a plain Python function (numba may inline it)
    else:
        return False
    return True


def _hash_function(h, disp, seen: set, found: list | None = None) -> None:
    """Hash a dispatcher and every jitted function it reaches: byte code, constants, closure
    cells, defaults, the numeric globals it reads, and the source text of every module it
    reaches (:func:`mpic._numba_cache.reach_digest`). ``seen`` holds the ids of the functions
    already hashed; ``found`` (if given) collects the dispatchers."""
    py = getattr(disp, "py_func", None)
    if py is None or id(py) in seen:
        return
    seen.add(id(py))
    if found is not None:
        found.append(disp)
    h.update(f"{py.__module__}.{py.__qualname__}".encode())
    # decorator options (fastmath, inline, _nrt, ...) change the compiled code too
    h.update(repr(sorted(getattr(disp, "targetoptions", {}).items())).encode())
    _hash_code(h, py.__code__)
    h.update(_numba_cache.reach_digest(py).encode())
    for i, cell in enumerate(py.__closure__ or ()):
        h.update(f"cell{i}".encode())
        try:
            value = cell.cell_contents
        except ValueError:  # an empty cell
            continue
        if not _hash_value(h, value, seen, found):
            h.update(repr(value).encode())
    for i, value in enumerate(py.__defaults__ or ()):
        h.update(f"default{i}".encode())
        if not _hash_value(h, value, seen, found):
            h.update(repr(value).encode())
    for name, value in sorted((py.__kwdefaults__ or {}).items()):
        h.update(f"kwdefault:{name}".encode())
        if not _hash_value(h, value, seen, found):
            h.update(repr(value).encode())
    names = py.__code__.co_names
    modules = [py.__globals__[n] for n in names if isinstance(py.__globals__.get(n), ModuleType)]
    for name in names:
        obj = py.__globals__.get(name)
        if obj is None:  # maybe an attribute of an imported module (``kin.jacobian``)
            obj = next((getattr(m, name) for m in modules if hasattr(m, name)), None)
        if obj is None or isinstance(obj, ModuleType):
            continue
        h.update(f"global:{name}".encode())
        _hash_value(h, obj, seen, found)


def build_key(problem: Problem, integrator: Integrator) -> str:
    """Hash identifying the compiled step of ``problem`` with ``integrator``."""
    return _key_and_dispatchers(problem, integrator)[0]


def _key_and_dispatchers(problem: Problem, integrator: Integrator) -> tuple[str, list]:
    """:func:`build_key` and every dispatcher the problem's functions reach."""
    h = hashlib.sha256()
    h.update(_TEMPLATE.read_bytes())
    h.update(Path(__file__).with_name("_layout.py").read_bytes())
    h.update(Path(__file__).with_name("input_rate.py").read_bytes())  # the template inlines it
    h.update(Path(__file__).with_name("_views.py").read_bytes())  # and this
    h.update(f"numba={nb.__version__};numpy={np.__version__};{integrator.name}".encode())
    # nx is a run-time value of the compiled step (the template reads it from x_k's length)
    h.update(repr(sorted((k, v) for k, v in problem.dims.items() if k != "nx")).encode())
    seen: set = set()
    found: list = []
    for name in FUNCTION_NAMES:
        h.update(name.encode())
        _hash_function(h, getattr(problem, name), seen, found)
    return h.hexdigest()[:20], found


#: The compiled step of each step method (:class:`~mpic.solver.options.StepMethod` value):
#: separate entries of the kernel module, each compiled on its first call.
STEP_ENTRIES = {"gradient": "step", "gauss_newton": "step_gauss_newton"}


def is_cached(key: str, step_method: str = "gradient") -> bool:
    """Whether the compiled step of kernel ``key`` (:func:`build_key`) for ``step_method``
    (``"gradient"`` or ``"gauss_newton"``) is in numba's disk cache, i.e. a new process loads
    it (about a second) instead of compiling it (tens of seconds)."""
    entry = STEP_ENTRIES.get(step_method)
    if entry is None:
        raise ValueError(f"step_method: expected one of {', '.join(STEP_ENTRIES)}, got "
                         f"{step_method!r}")
    return any((cache_dir() / "__pycache__").glob(f"kernels_{key}.{entry}-*.nbc"))


def load_kernels(problem: Problem, integrator: Integrator) -> ModuleType:
    """The kernel module (``step``, ``reset``) of ``problem``: loaded, cached or built."""
    key, dispatchers = _key_and_dispatchers(problem, integrator)
    mod = _LOADED.get(key)
    if mod is not None:
        return mod
    # the step links the problem's functions as compiled by their own dispatchers: make sure
    # their disk caches are keyed on every source they reach (stale inner caches otherwise)
    for disp in dispatchers:
        _numba_cache.refresh(disp)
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
