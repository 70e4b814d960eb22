import numpy as np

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
