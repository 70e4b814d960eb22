"""Cost of :meth:`mpic.ocp.InteractionOCP.update`, the per-step write of K̄ and the references.

The OCP of a scenario (``--scenario``, default chalk: Table I, N_hor = 30, the Lissajous pose
reference and the 5 N force reference, evaluated by Python functions; force-foam: constant
references) as the controller builds it; ``update`` is called at the controller's arguments of
a step in contact (a K̄, the anchor, the measured q, F, p) for ``--calls`` steps of 10 ms,
after a warm-up. Prints one JSON line: median, min, p99 and max per call [µs] over
``--repeats`` blocks, plus the grid-row and constant-data sizes (what the solver reads).

Compare two trees in one session, alternating (this machine is noisy)::

    for i in 1 2 3; do
      PYTHONPATH=/path/to/main/src python benchmarks/ocp_update.py
      PYTHONPATH=src python benchmarks/ocp_update.py
    done
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from mpic.robot.kinematics import forward_kinematics
from mpic.robot.panda import Q_READY
from mpic.scenarios.registry import SCENARIOS
from mpic.scenarios.runner import build


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=200, help="update calls per block")
    ap.add_argument("--repeats", type=int, default=50, help="timed blocks")
    ap.add_argument("--scenario", default="chalk", help="a Panda scenario (default chalk)")
    args = ap.parse_args()
    mpc = build(SCENARIOS[args.scenario]()).mpc
    ocp = mpc.ocp
    q = Q_READY  # the scenario's arm is the Panda
    pose = forward_kinematics(ocp.chain, q)
    K = np.zeros((6, 6))
    K[2, 2] = 500.0
    F = np.array([0.0, 0.0, -5.0, 0.0, 0.0, 0.0])
    p_now = np.concatenate([pose.position, np.zeros(3)])
    anchor = ocp.anchor(0.0, pose.rotation)
    for k in range(200):  # warm-up (compiles the reference kernels)
        ocp.update(0.01 * k, K, anchor, q, F, p_now)
    per_call = np.empty(args.repeats)
    for r in range(args.repeats):
        t0 = time.perf_counter()
        for k in range(args.calls):
            ocp.update(2.0 + 0.01 * k, K, anchor, q, F, p_now)
        per_call[r] = (time.perf_counter() - t0) / args.calls * 1e6
    constants = getattr(ocp, "constants", None)
    print(json.dumps({
        "scenario": args.scenario,
        "update_us_median": round(float(np.median(per_call)), 3),
        "update_us_min": round(float(per_call.min()), 3),
        "update_us_p99": round(float(np.percentile(per_call, 99)), 3),
        "update_us_max": round(float(per_call.max()), 3),
        "grid_row_floats": int(ocp.params.shape[1]),
        "grid_bytes": int(ocp.params.nbytes),
        "constant_floats": None if constants is None else int(constants.size),
    }))


if __name__ == "__main__":
    main()
