"""numba's disk cache keyed on every source a kernel reaches (mpic._numba_cache)."""

import subprocess
import sys

import numba as nb
import pytest

import mpic.scenarios.runner  # noqa: F401 -- many subpackages imported, none may leak in
from mpic import _numba_cache as nc
from mpic.ocp import model
from mpic.robot import kinematics


def test_mpic_kernels_cache_with_the_reach_locator():
    for disp in (model.f, kinematics.fk_kernel):
        assert isinstance(disp._cache._impl.locator, nc.ReachLocator)


def test_the_ocp_reaches_kinematics_and_nothing_installed():
    names = [m.__name__ for m in nc.reached_modules(model.f.py_func)]
    assert "mpic.ocp.model" in names and "mpic.robot.kinematics" in names
    assert not any(n.partition(".")[0] in ("numpy", "numba", "llvmlite") for n in names)
    assert "mpic.scenarios.runner" not in names and "mpic.sim.plant" not in names


def test_a_package_does_not_bring_its_imported_submodules(tmp_path, monkeypatch):
    (tmp_path / "mpic_test_binds_package.py").write_text(
        "import mpic.robot.kinematics\n\n\ndef fn():\n    return mpic.robot.kinematics\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    import mpic_test_binds_package as m

    names = [x.__name__ for x in nc.reached_modules(m.fn)]
    # `mpic` is bound, but the submodules this process happened to import are not followed:
    # the digest must not depend on the import order
    assert "mpic" in names and "mpic_test_binds_package" in names
    assert "mpic.scenarios.runner" not in names and "mpic.robot.kinematics" not in names
    sys.modules.pop("mpic_test_binds_package")


def test_the_digest_follows_the_reached_source(tmp_path, monkeypatch):
    dep = tmp_path / "mpic_test_dep.py"
    dep.write_text("K = 1.0\n")
    (tmp_path / "mpic_test_user.py").write_text("import mpic_test_dep\n\n\ndef fn():\n"
                                                "    return mpic_test_dep.K\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    import mpic_test_user as m

    before = nc.reach_digest(m.fn)
    assert nc.reach_digest(m.fn) == before
    dep.write_text("K = 2.0  # edited\n")
    assert nc.reach_digest(m.fn) != before
    for name in ("mpic_test_user", "mpic_test_dep"):
        sys.modules.pop(name)


def test_refresh_moves_a_plain_cache_to_the_reach_locator(monkeypatch):
    plain = [c for c in nc._cache_impl()._locator_classes if c is not nc.ReachLocator]
    monkeypatch.setattr(nc._cache_impl(), "_locator_classes", plain)

    @nb.njit(cache=True)
    def early(x):
        return x + 1.0

    assert not isinstance(early._cache._impl.locator, nc.ReachLocator)
    monkeypatch.undo()
    nc.refresh(early)
    assert isinstance(early._cache._impl.locator, nc.ReachLocator)
    assert early(1.0) == 2.0


def test_refresh_leaves_an_uncached_function_alone():
    @nb.njit
    def uncached(x):
        return x

    nc.refresh(uncached)
    with pytest.raises(AttributeError):
        uncached._cache._impl  # noqa: B018 -- NullCache: no locator at all


def test_importing_mpic_does_not_import_numba_but_numba_gets_the_locator():
    code = ("import sys, mpic; print('numba' in sys.modules); import numba; "
            "from mpic import _numba_cache as nc; "
            "print(nc._cache_impl()._locator_classes[0] is nc.ReachLocator); "
            "from mpic.robot import kinematics; "
            "print(type(kinematics.fk_kernel._cache._impl.locator).__name__)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=300)
    assert out.stdout.split() == ["False", "True", "ReachLocator"]


_STAMPS = """
import importlib, json, sys
for name in sys.argv[1:]:
    importlib.import_module(name)
import mpic.ocp.model, mpic.robot.kinematics, mpic.control.stream, mpic.sim.observer
from mpic import _numba_cache as nc
out = {}
for mname, mod in sorted(sys.modules.items()):
    if not mname.startswith("mpic"):
        continue
    for key, value in sorted(vars(mod).items()):
        loc = getattr(getattr(getattr(value, "_cache", None), "_impl", None), "locator", None)
        if isinstance(loc, nc.ReachLocator):
            out[f"{mname}.{key}"] = loc._digest
print(json.dumps(out))
"""


def test_stamps_do_not_depend_on_the_import_order():
    """A stamp that changed with what else a process imported would make processes overwrite
    each other's cache (a recompile every start)."""
    import json

    def stamps(*first):
        out = subprocess.run([sys.executable, "-c", _STAMPS, *first], capture_output=True,
                             text=True, check=True, timeout=300)
        return json.loads(out.stdout)

    alone = stamps()
    after_all = stamps("mpic.scenarios.runner", "mpic.cli", "mpic.interaction", "mpic.bridge")
    assert len(alone) >= 20
    assert {k: after_all[k] for k in alone} == alone
