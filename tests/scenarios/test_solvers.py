import dataclasses
import io
import multiprocessing
import sys
import types

import pytest

from mpic.scenarios import solvers
from mpic.scenarios.bench import STEP_METHODS, bench_config
from mpic.scenarios.bounds import EXTRA_SCENARIOS
from mpic.scenarios.config import apply_overrides
from mpic.scenarios.progress import Reporter
from mpic.scenarios.registry import SCENARIOS
from mpic.scenarios.runner import build_constraints, solver_key


def test_one_compiled_solver_serves_every_paper_scenario_and_the_bench():
    cfgs = {n: f() for n, f in SCENARIOS.items() if n not in EXTRA_SCENARIOS}
    cfgs["bench"] = bench_config(100)
    # one compiled solver per arm (its joints and base are compiled into the kinematics,
    # mpic.robot.codegen; the tool is not): the Panda's scenarios and the bench share one
    panda, iiwa, ur5e = solvers.plan(cfgs)
    assert panda.names == ("force-foam", "force-rigid", "force-rigid-wrong", "force-sine",
                           "chalk", "bench")
    assert iiwa.names == ("force-foam-iiwa14", "chalk-iiwa14")
    assert ur5e.names == ("force-foam-ur5e",)
    paper = {n: cfgs[n] for n in panda.names}
    (group,) = solvers.plan(paper)
    assert group.label == "the MPC solver"
    assert group.step_methods == ("gradient",)
    # the bench times both step methods: each is its own compiled entry of the one solver
    (group,) = solvers.plan(paper, {"bench": STEP_METHODS})
    assert group.step_methods == ("gradient", "gauss_newton")
    # task-frame weights: the full 6x6 weight kernels, a solver of their own
    with_tilted = solvers.plan({**cfgs, "force-tilted": SCENARIOS["force-tilted"]()})
    assert [g.names for g in with_tilted] == [panda.names, iiwa.names, ur5e.names,
                                              ("force-tilted",)]
    assert solvers.plan({"force-sine": cfgs["force-sine"]})[0].label == (
        "the force-sine problem's solver")


def test_bounds_weights_and_the_robot_model_order_are_not_compiled_in():
    chalk = SCENARIOS["chalk"]()
    m = chalk.mpc
    other = dataclasses.replace(chalk, mpc=dataclasses.replace(
        m, F_min=(0.0, -8.0, -8.0, -1.0, -1.0, -1.0), p_max=(1.0,) * 6, joint_limits=False,
        w_p=(1.0,) * 6))
    assert solver_key(other) == solver_key(chalk)
    lagged = dataclasses.replace(chalk, model=dataclasses.replace(chalk.model, lag_s=None))
    assert solver_key(lagged) == solver_key(chalk)  # nx 33 vs 26: a run-time value
    steps = dataclasses.replace(chalk, mpc=dataclasses.replace(m, n_hor=20, horizon=0.2))
    assert solver_key(steps) == solver_key(chalk)


@pytest.mark.parametrize("override,field,index,value", [
    ("mpc.F_max[0]=20", "F_max", 0, 20.0),
    ("mpc.F_min[2]=-6", "F_min", 2, -6.0),
    ("mpc.p_min[2]=0.1", "p_min", 2, 0.1),
    ("mpc.p_max[0]=1.5", "p_max", 0, 1.5),
])
def test_a_bound_set_on_the_command_line_never_recompiles(override, field, index, value):
    """`--set mpc.F_max[0]=20` and the like: the bound reaches the constraints, the compiled
    step stays the same (every box row is compiled in, unbounded ones masked)."""
    for name in ("force-sine", "chalk"):
        cfg = SCENARIOS[name]()
        changed = apply_overrides(cfg, override)
        assert getattr(build_constraints(changed), field)[index] == value
        assert getattr(build_constraints(changed), field) != getattr(build_constraints(cfg),
                                                                      field)
        assert solver_key(changed) == solver_key(cfg)


@pytest.mark.slow
def test_a_changed_bound_reuses_the_loaded_step():
    from mpic.scenarios.runner import build

    cfg = SCENARIOS["force-sine"]()
    first = build(cfg).mpc.solver
    second = build(apply_overrides(cfg, "mpc.F_max[0]=20")).mpc.solver
    assert second._kern is first._kern  # the same compiled module: nothing was compiled
    assert second.problem.nh == first.problem.nh


@pytest.mark.slow
def test_solver_key_is_the_key_of_the_solver_the_run_builds():
    from mpic.scenarios.runner import build
    from mpic.solver._build import build_key

    for name in ("force-sine", "chalk", "force-tilted"):
        cfg = SCENARIOS[name]()
        mpc = build(cfg).mpc
        assert solver_key(cfg) == build_key(mpc.solver.problem, mpc.options.integrator)


@pytest.fixture
def fake_runner(monkeypatch):
    built = []

    def build(cfg):
        if cfg == "bad":
            raise RuntimeError("no compiler")
        built.append(cfg)

    monkeypatch.setitem(sys.modules, "mpic.scenarios.runner",
                        types.SimpleNamespace(build=build, solver_key=lambda cfg: cfg))
    return built


def test_prepare_compiles_what_is_not_cached_with_a_line_each(fake_runner):
    groups = [solvers.SolverGroup("k1", ("force-foam", "force-sine"), "cfg1", cached=False),
              solvers.SolverGroup("k2", ("chalk",), "cfg2", cached=True),
              solvers.SolverGroup("k3", ("bench",), "cfg3", cached=False)]
    err = io.StringIO()
    times = solvers.prepare(groups, Reporter(stream=err, interactive=False), jobs=1)
    assert fake_runner == ["cfg1", "cfg3"]  # the cached one is loaded by its run
    assert set(times) == {"the force problem's solver", "the bench problem's solver"}
    lines = err.getvalue().splitlines()
    assert lines[0].startswith("mpic: compiling the force problem's solver (1 of 2; first run "
                               "only, cached in ")
    assert lines[0].endswith(") for force-foam, force-sine")
    assert lines[1].startswith("mpic: compiled the force problem's solver in ")
    assert lines[2].startswith("mpic: compiling the bench problem's solver (2 of 2; ")
    assert len(lines) == 4
    assert solvers.prepare(groups[1:2], Reporter(stream=err), jobs=2) == {}  # all cached


def test_compile_child_answers_through_its_pipe(fake_runner, monkeypatch):
    monkeypatch.setattr(solvers.signal, "signal", lambda *a: None)
    for cfg, ok in (("cfg", True), ("bad", False)):
        parent, child = multiprocessing.Pipe(duplex=False)
        solvers._child(cfg, (), child)
        got_ok, value = parent.recv()
        assert got_ok is ok
        assert isinstance(value, float) if ok else value == "RuntimeError: no compiler"


def test_compile_jobs_are_the_idle_cores(monkeypatch):
    monkeypatch.setenv("MPIC_COMPILE_JOBS", "3")
    assert solvers.compile_jobs() == 3
    monkeypatch.delenv("MPIC_COMPILE_JOBS")
    monkeypatch.setattr(solvers.os, "sched_getaffinity", lambda pid: {0, 1})
    for load, jobs in ((0.1, 2), (0.9, 1), (3.5, 1)):
        monkeypatch.setattr(solvers.os, "getloadavg", lambda load=load: (load, 0.0, 0.0))
        assert solvers.compile_jobs() == jobs


def test_a_long_compile_shows_it_is_alive():
    import time

    err = io.StringIO()
    with solvers._Ticker(Reporter(stream=err, interactive=False), "compiling x", every=0.05):
        time.sleep(0.2)
    lines = err.getvalue().splitlines()
    assert lines and all(ln.startswith("mpic: still compiling x (") for ln in lines)
    quiet = io.StringIO()
    with solvers._Ticker(Reporter(stream=quiet, quiet=True), "compiling x", every=0.05):
        time.sleep(0.1)
    assert quiet.getvalue() == ""
