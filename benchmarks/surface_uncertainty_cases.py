"""A declared surface uncertainty (``safety.surface_uncertainty_m=0.01``) on foam, table and
board: the fault matrix's criteria over the cases that stress the guarded approach.

Cases, on force-foam, force-rigid and chalk, each with 10 mm declared:

* the surface where modelled (``unc``), 10 mm early (``unc+early``), early with the online
  estimate (``unc+early+est``), 10 mm late (``unc+late``);
* a 0.5 N pressing offset of the force reading (:class:`mpic.scenarios.faults.ForceOffset`) from
  t = 0 or from the approach on, the surface where modelled or 10 mm early
  (``off-start+unc``, ``off-approach+unc+early``, ...): an offset reads as "in contact" and
  turns the guard off.

Per case: the criteria that fail (``pass`` when none; L F P R S as in ``mpic faults``: limits,
force limit, penetration, recovery, reporting) and the 1 kHz peak pressing force [N]. The
session notes compare variants of the guard with this table (e.g. a braked cap, a cap held
until the touch is confirmed, a slower guard speed: ``--set safety.guard_speed_m_s=0.005``).

Run: ``python benchmarks/surface_uncertainty_cases.py [--set KEY=VALUE ...] [--only TEXT]``
(``--set``: an extra override for every case; ``--only``: cases whose id contains TEXT).
"""

from __future__ import annotations

import argparse

from mpic.scenarios import faults as F
from mpic.scenarios.faults import Case, ForceOffset

UNC = "safety.surface_uncertainty_m=0.01"
EARLY, LATE = "model.surface_offset_m=-0.01", "model.surface_offset_m=0.01"


def cases(extra: tuple[str, ...] = ()) -> list[Case]:
    """The declared-uncertainty cases (module docstring), each with ``extra`` overrides."""
    out = []
    for scenario in ("force-foam", "force-rigid", "chalk"):
        for at in ("start", "approach"):
            off = (ForceOffset(0.0),)
            out.append(Case(f"off-{at}+unc", scenario, off, at=at, overrides=(UNC, *extra)))
            out.append(Case(f"off-{at}+unc+early", scenario, off, at=at,
                            overrides=(UNC, EARLY, *extra)))
        out.append(Case("unc", scenario, at="start", overrides=(UNC, *extra)))
        out.append(Case("unc+early", scenario, at="start", overrides=(UNC, EARLY, *extra)))
        out.append(Case("unc+early+est", scenario, at="start",
                        overrides=(UNC, EARLY, "model.estimate=true", *extra)))
        out.append(Case("unc+late", scenario, at="start", overrides=(UNC, LATE, *extra)))
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--only", default="", metavar="TEXT")
    args = ap.parse_args(argv)
    selected = [c for c in cases(tuple(args.set)) if args.only in c.id]
    for r in F.run_matrix(selected, baselines=True):
        if r.case.name == "fault-free":
            continue
        bad = "".join(k for k, c in r.criteria.items() if c.applicable and not c.passed)
        print(f"{r.case.id:42s} {bad or 'pass':6s} {r.metrics.get('peak_force_N'):7.2f}")


if __name__ == "__main__":
    main()
