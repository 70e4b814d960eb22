"""numba's on-disk cache, keyed on every source a compiled function can reach.

numba stamps a ``cache=True`` function's index with its own source file only, yet inlines and
links the code of the functions it calls: after an edit of ``robot/kinematics.py``, the cached
``ocp/model.py`` kernels (and any cached caller in another module) still hold the old
kinematics until ``__pycache__`` is deleted (numba issue #6845). :func:`install` (run when
:mod:`mpic` is imported) puts :class:`ReachLocator` first in numba's locator list: it keeps
numba's cache location and adds to the stamp a digest of the sources of every module the
function reaches (:func:`reach_digest`), so an edit anywhere in that reach starts a fresh index.

Reach
-----
From the function's module and its closure cells: every module bound as a global, and the
defining module of every global function, class or dispatcher, recursively, over *tracked*
modules only: those of :mod:`mpic` and any module not installed under the interpreter's
standard library or site-packages (installed packages change only by reinstalling, which
rewrites every file, so numba's own stamp sees it). A package contributes its ``__init__`` but
not the submodules that happen to be imported as its attributes (that set depends on the
process's import order; a digest that did would thrash the cache). The reach is taken when the
function is decorated, so a module imported *after* the definition is not part of it.

Importing :mod:`mpic` does not import numba (the configuration and the CLI's errors stay
fast): if numba is not loaded yet, :func:`install` hooks its import and puts the locator in
place the moment ``numba.core.caching`` has run, before any function can be decorated.
Functions decorated before :mod:`mpic` was imported keep numba's plain locator;
:func:`refresh` re-creates their cache with this one (the solver does so for every function of
a problem before compiling it).
"""

from __future__ import annotations

import functools
import hashlib
import importlib.abc
import importlib.util
import os
import site
import sys
import sysconfig
from types import ModuleType
from typing import Any

__all__ = ["ReachLocator", "install", "reach_digest", "reached_modules", "refresh"]

_CACHING = "numba.core.caching"


def _cache_impl():
    """numba's ``CacheImpl`` (``_CacheImpl`` in older versions), which holds the locator list."""
    caching = sys.modules.get(_CACHING) or importlib.import_module(_CACHING)
    return getattr(caching, "CacheImpl", None) or caching._CacheImpl


@functools.cache
def _installed_roots() -> tuple[str, ...]:
    paths = sysconfig.get_paths()
    roots = {paths[k] for k in ("stdlib", "platstdlib", "purelib", "platlib") if k in paths}
    roots.update(getattr(site, "getsitepackages", list)())
    user = getattr(site, "getusersitepackages", lambda: None)()
    if user:
        roots.add(user)
    return tuple(os.path.join(os.path.realpath(r), "") for r in roots)


def _tracked(mod: ModuleType) -> bool:
    file = getattr(mod, "__file__", None)
    return isinstance(file, str) and _tracked_file(mod.__name__.partition(".")[0], file)


@functools.cache
def _tracked_file(top: str, file: str) -> bool:
    if not file.endswith(".py"):
        return False
    return top == "mpic" or not os.path.realpath(file).startswith(_installed_roots())


def _module_of(obj: Any) -> ModuleType | None:
    if isinstance(obj, ModuleType):
        return obj
    target = getattr(obj, "py_func", obj)
    try:
        name = getattr(target, "__module__", None)
    except Exception:  # noqa: BLE001 -- exotic objects may raise on attribute access
        return None
    return sys.modules.get(name) if isinstance(name, str) else None


def reached_modules(py_func) -> list[ModuleType]:
    """The tracked modules ``py_func`` reaches (see the module docstring), sorted by name."""
    start = [sys.modules.get(py_func.__module__)]
    for cell in py_func.__closure__ or ():
        try:
            start.append(_module_of(cell.cell_contents))
        except ValueError:  # an empty cell
            continue
    found: dict[str, ModuleType] = {}
    todo = [m for m in start if m is not None and _tracked(m)]
    while todo:
        mod = todo.pop()
        if mod.__name__ in found:
            continue
        found[mod.__name__] = mod
        package = mod.__name__ + "." if hasattr(mod, "__path__") else None
        for value in list(vars(mod).values()):
            dep = _module_of(value)
            if dep is None or dep.__name__ in found or not _tracked(dep):
                continue
            if package and isinstance(value, ModuleType) and dep.__name__.startswith(package):
                continue  # a submodule set as the package's attribute by its own import
            todo.append(dep)
    return [found[k] for k in sorted(found)]


@functools.cache
def _file_digest(path: str, mtime_ns: int, size: int) -> bytes:
    with open(path, "rb") as fh:
        return hashlib.sha256(fh.read()).digest()


def reach_digest(py_func) -> str:
    """sha256 over the name and source text of every module ``py_func`` reaches."""
    h = hashlib.sha256()
    for mod in reached_modules(py_func):
        st = os.stat(mod.__file__)
        h.update(mod.__name__.encode())
        h.update(_file_digest(mod.__file__, st.st_mtime_ns, st.st_size))
    return h.hexdigest()


class ReachLocator:
    """numba's own locator for the function (same cache directory and file names), with the
    source stamp extended by :func:`reach_digest` (numba's ``_CacheLocator`` interface, by
    duck typing, so that defining it needs no numba import)."""

    def __init__(self, inner, py_func):
        self._inner = inner
        self._digest = reach_digest(py_func)

    def ensure_cache_path(self):
        return self._inner.ensure_cache_path()

    def get_cache_path(self):
        return self._inner.get_cache_path()

    def get_disambiguator(self):
        return self._inner.get_disambiguator()

    def get_source_stamp(self):
        return (self._inner.get_source_stamp(), self._digest)

    @classmethod
    def from_function(cls, py_func, py_file):
        for other in _cache_impl()._locator_classes:
            if other is cls:
                continue
            inner = other.from_function(py_func, py_file)
            if inner is not None:
                return cls(inner, py_func)
        return None


def _insert() -> None:
    classes = _cache_impl()._locator_classes
    if ReachLocator not in classes:
        classes.insert(0, ReachLocator)


class _AfterCachingImport(importlib.abc.MetaPathFinder):
    """Finds nothing itself; when ``numba.core.caching`` is imported, wraps its loader so the
    locator is inserted right after the module has run."""

    def find_spec(self, name, path=None, target=None):
        if name != _CACHING:
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(name)
        if spec is None or spec.loader is None:
            return spec
        run = spec.loader.exec_module

        def exec_module(module):
            run(module)
            _insert()

        spec.loader.exec_module = exec_module
        return spec


def install() -> None:
    """Put :class:`ReachLocator` first in numba's locator list (idempotent): now if numba is
    loaded, else as soon as it is (without importing it)."""
    if _CACHING in sys.modules:
        _insert()
    elif not any(isinstance(f, _AfterCachingImport) for f in sys.meta_path):
        sys.meta_path.insert(0, _AfterCachingImport())


def refresh(dispatcher) -> None:
    """Re-create ``dispatcher``'s disk cache with :class:`ReachLocator` if it caches with
    another locator (decorated before :func:`install`); a no-op without ``cache=True``."""
    impl = getattr(getattr(dispatcher, "_cache", None), "_impl", None)
    if impl is not None and not isinstance(impl.locator, ReachLocator):
        dispatcher.enable_caching()
