"""The bridge on franka-sim: a simulated FR3 behind the real Franka protocol on 127.0.0.1:1337,
driven through franky (libfranka 0.21) exactly as a real FR3 would be.

franka-sim pins numpy==1.26.4 and mujoco<3.3, so it lives in its own virtual environment; the
test starts its server with that interpreter (``$MPIC_FRANKA_SIM_PYTHON``, or this one if it
has franka_sim) and mpic's own FR3 MJCF through ``$FR3_MJCF`` (offline). It skips, saying why,
when franky or that interpreter is missing (README "Running on a Franka" sets both up; CI does).
"""

import importlib.util
import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

from mpic.bridge import events_summary, run, tasks
from mpic.bridge.franka import FrankaRobot
from mpic.bridge.sim import fr3_mjcf

pytestmark = pytest.mark.slow

PORT = 1337  # libfranka's fixed FCI port
STARTUP_S = 60.0
#: tracking tolerance of the 5 cm square on franka-sim [m] (see the test's docstring)
RMS_TOL_M, MAX_TOL_M = 0.003, 0.010

_LAUNCH = """
import logging, sys
logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
from franka_sim import FrankaSimServer
server = FrankaSimServer(host="127.0.0.1", port=1337, enable_gripper=False, physics="mujoco")
try:
    server.start()
except KeyboardInterrupt:
    pass
finally:
    server.stop()
"""


def _sim_python():
    exe = os.environ.get("MPIC_FRANKA_SIM_PYTHON")
    if exe:
        return exe if os.path.exists(exe) else None
    return sys.executable if importlib.util.find_spec("franka_sim") else None


def _port_busy() -> bool:
    with socket.socket() as s:
        s.settimeout(0.5)
        return s.connect_ex(("127.0.0.1", PORT)) == 0


@pytest.fixture
def franka_sim(tmp_path):
    if importlib.util.find_spec("franky") is None:
        pytest.skip("franky is not installed (pip install '.[test]' or '.[franka]' installs "
                    "franky-control from PyPI)")
    exe = _sim_python()
    if exe is None:
        pytest.skip("franka-sim not found: it pins numpy==1.26.4 and mujoco<3.3, so install it "
                    "in its own venv (python -m venv V && V/bin/pip install franka-sim) and set "
                    "MPIC_FRANKA_SIM_PYTHON=V/bin/python")
    if _port_busy():
        pytest.skip(f"127.0.0.1:{PORT} is in use (another franka-sim or robot server)")
    mjcf = tmp_path / "fr3.xml"
    mjcf.write_text(fr3_mjcf())
    log_path = tmp_path / "franka-sim.log"
    env = dict(os.environ, FR3_MJCF=str(mjcf))
    with open(log_path, "w") as log_file:
        proc = subprocess.Popen([exe, "-c", _LAUNCH], stdout=log_file, stderr=subprocess.STDOUT,
                                env=env, start_new_session=True)
    try:
        deadline = time.monotonic() + STARTUP_S
        while "simulation loop" not in log_path.read_text():
            if proc.poll() is not None or time.monotonic() > deadline:
                pytest.fail(f"franka-sim did not start:\n{log_path.read_text()[-3000:]}")
            time.sleep(0.2)
        yield log_path
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(timeout=5)


def test_square_on_franka_sim(franka_sim, record_property):
    """The 5 cm square in 8 s through franky's joint impedance loop: no libfranka error, no
    safety fallback, the tool point within RMS_TOL_M (rms) and MAX_TOL_M (max) of the path.

    Tolerances: the same loop on mpic's own plant (``--dry-run``) tracks to 0.3 mm rms / 1.2 mm
    max; franka-sim adds a 1-2 ms torque delay, its 0.86-0.95x real-time rate (the robot's
    clock, which the references follow, runs slower than the 10 ms wall-clock periods) and
    franky's Coriolis model of another inertia set, so an order of magnitude is allowed."""
    task = tasks.square()
    robot = FrankaRobot("127.0.0.1", task.chain, task.kp, task.kd, dt=task.mpc.dt,
                        realtime=False)  # VM: real-time enforcement trips on scheduling stalls
    t0 = time.monotonic()
    res = run(robot, task.mpc, task.q0, task.duration)
    wall = time.monotonic() - t0
    err = tasks.tracking_error(task, res.log)
    record_property("square", {"ended": res.ended, "wall_s": wall, **err})
    print(f"franka-sim square: {res.ended} {res.message!r}; {err['steps']} steps in "
          f"{wall:.1f} s wall; rms {err['rms_m'] * 1e3:.2f} mm, max {err['max_m'] * 1e3:.2f} mm;"
          f" robot time {res.log['t'][np.isfinite(res.log['t'])][-1]:.2f} s; "
          f"events {events_summary(res.log['events'])}; stream limited at steps "
          f"{np.flatnonzero(res.log['limited']).tolist()}")
    assert res.ok, (res.ended, res.message, franka_sim.read_text()[-3000:])
    assert err["steps"] == int(round(task.duration / task.mpc.dt))
    # deadlines are enforced as on the robot: a solve delayed by the machine's load may fall
    # back (reported); the command stream shapes the start from rest (the MPC's first targets
    # ask for more speed than the jerk and acceleration limits give in 10 ms: steps 0-3) and,
    # measured in one of three runs, two single steps mid-run (RATE_LIMIT, the target stretched
    # into the next period); anything else the safety layer does would be a failure
    events = events_summary(res.log["events"])
    assert set(events) <= {"DEADLINE_MISSED", "RATE_LIMIT"}, events
    assert events.get("DEADLINE_MISSED", 0) <= 0.02 * err["steps"], events
    assert np.count_nonzero(res.log["limited"]) <= 0.02 * err["steps"], events
    assert err["rms_m"] <= RMS_TOL_M and err["max_m"] <= MAX_TOL_M, err
