"""benchmarks/surface_uncertainty_cases.py: 24 declared-uncertainty cases, each with the
uncertainty declared and its own surface and offset, the extra overrides on every one; one
case runs through the matrix's criteria."""

import importlib.util
from pathlib import Path

_PATH = Path(__file__).resolve().parents[2] / "benchmarks" / "surface_uncertainty_cases.py"
_spec = importlib.util.spec_from_file_location("surface_uncertainty_cases", _PATH)
st = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(st)


def test_the_cases_declare_the_uncertainty_and_carry_the_extra_overrides():
    cs = st.cases(("safety.guard_speed_m_s=0.005",))
    assert len(cs) == 24 and len({c.id for c in cs}) == 24
    for c in cs:
        assert st.UNC in c.overrides and "safety.guard_speed_m_s=0.005" in c.overrides
        assert (st.EARLY in c.overrides) == ("early" in c.name)
        assert (st.LATE in c.overrides) == ("late" in c.name)
        assert bool(c.faults) == c.name.startswith("off-")


def test_the_table_where_modelled_passes_with_the_uncertainty_declared(capsys):
    """The table where modelled with 10 mm declared passes every criterion (7.60 N against
    5 N and R failed before the task waited for the guarded approach)."""
    st.main(["--only", "force-rigid/unc"])
    rows = {line.split()[0]: line.split()[1:] for line in capsys.readouterr().out.splitlines()}
    assert rows["force-rigid/unc"][0] == "pass" and float(rows["force-rigid/unc"][1]) <= 5.0
    assert set(rows) == {"force-rigid/unc", "force-rigid/unc+early", "force-rigid/unc+early+est",
                         "force-rigid/unc+late"}
