import subprocess
import sys

import numpy as np
import pytest

import mpic
from mpic import cli
from mpic.robot import panda


def test_version_and_cli_help(capsys):
    assert mpic.__version__
    assert cli.main([]) == 0
    assert "mpic" in capsys.readouterr().out


def test_panda_tables_are_consistent():
    n = panda.N_JOINTS
    for table in (
        panda.DH_A,
        panda.DH_D,
        panda.DH_ALPHA,
        panda.Q_MIN,
        panda.Q_MAX,
        panda.DQ_MAX,
        panda.TAU_MAX,
        panda.LINK_MASS,
    ):
        assert table.shape == (n,)
    assert np.all(panda.Q_MIN < panda.Q_MAX)
    assert np.all((panda.Q_READY > panda.Q_MIN) & (panda.Q_READY < panda.Q_MAX))
    assert panda.LINK_COM.shape == (n, 3) and panda.LINK_INERTIA.shape == (n, 6)


_BLOCKED_IMPORT = """
import importlib.abc
import sys

BLOCKED = ("mujoco", "matplotlib")


class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.partition(".")[0] in BLOCKED:
            raise ModuleNotFoundError(f"blocked by the test: {name}", name=name)
        return None


sys.meta_path.insert(0, Block())
import {module}  # noqa: E402

try:
    import mujoco  # noqa: F401
except ModuleNotFoundError:
    pass
else:
    raise SystemExit("the blocker does not work")
leaked = sorted(m for m in sys.modules if m.partition(".")[0] in BLOCKED)
print("ok" if not leaked else leaked)
"""


@pytest.mark.parametrize("module", ["mpic.control", "mpic.ocp", "mpic.solver"])
def test_core_layers_import_without_mujoco_or_matplotlib(module):
    res = subprocess.run([sys.executable, "-c", _BLOCKED_IMPORT.replace("{module}", module)],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.strip() == "ok"
