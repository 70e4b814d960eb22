"""The on-disk cache of generated and compiled code (solver steps, per-chain kinematics)."""

from __future__ import annotations

import importlib.util
import os
import sys
import tempfile
from pathlib import Path
from types import ModuleType

__all__ = ["cache_dir", "import_generated"]


def cache_dir() -> Path:
    """``$MPIC_CACHE_DIR`` if set, else ``~/.cache/mpic/solver``."""
    env = os.environ.get("MPIC_CACHE_DIR")
    return Path(env) if env else Path.home() / ".cache" / "mpic" / "solver"


def import_generated(subdir: str, stem: str, source: str) -> ModuleType:
    """Write ``source`` to ``cache_dir()/subdir/<stem>.py`` (atomically, if not there with this
    text) and import it as the module ``mpic_<stem>`` (once per process).

    numba's ``cache=True`` then works for the module's jitted functions as for any file: the
    caller makes ``stem`` a hash of everything the compiled code depends on.
    """
    name = f"mpic_{stem}"
    mod = sys.modules.get(name)
    if mod is not None:
        return mod
    directory = cache_dir() / subdir
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"{stem}.py"
    if not path.exists() or path.read_text() != source:
        fd, tmp = tempfile.mkstemp(dir=directory, suffix=".tmp")
        with os.fdopen(fd, "w") as fh:
            fh.write(source)
        os.replace(tmp, path)
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    try:
        spec.loader.exec_module(mod)
    except BaseException:
        del sys.modules[name]
        raise
    return mod
