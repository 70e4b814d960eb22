"""The scenarios' compiled references against the NumPy expressions they replace, bit for bit
(the closed loop is sensitive to the last bit of its references)."""

import numpy as np
import pytest

from mpic.scenarios import runner
from mpic.scenarios.config import ReferenceConfig
from mpic.scenarios.reference_kernels import lissajous_position_kernel, scaled_rows_kernel
from mpic.scenarios.registry import chalk, force_foam, force_rigid, force_sine


def test_lissajous_position_is_path_at_and_the_landing():
    rng = np.random.default_rng(0)
    for _ in range(200):
        ref = ReferenceConfig(kind="lissajous",
                              lissajous_amplitude=tuple(rng.uniform(0.01, 0.2, 2)),
                              lissajous_freq=tuple(rng.uniform(0.01, 0.5, 2)),
                              lissajous_center=tuple(rng.uniform(-0.5, 0.5, 2)))
        t = rng.uniform(0.0, 40.0) + np.linspace(0.0, 0.3, 30)
        s = runner._quintic(rng.uniform(-0.5, 1.5, 30))
        axis = int(rng.integers(3))
        inplane = [i for i in range(3) if i != axis]
        p0a, dx = rng.normal(), rng.normal() * 0.1
        out = np.empty((30, 3))
        lissajous_position_kernel(out, t, s, axis, inplane[0], inplane[1], p0a, dx,
                                  np.asarray(ref.lissajous_center),
                                  np.asarray(ref.lissajous_amplitude),
                                  2.0 * np.pi * np.asarray(ref.lissajous_freq))
        assert np.array_equal(out[:, inplane], ref.path_at(t))
        assert np.array_equal(out[:, axis], p0a + s * dx)


def test_scaled_rows_is_outer():
    rng = np.random.default_rng(1)
    for _ in range(100):
        s, v = rng.normal(size=30), rng.normal(size=6)
        out = np.empty((30, 6))
        scaled_rows_kernel(out, s, v)
        assert np.array_equal(out, np.outer(s, v))


@pytest.mark.parametrize("make", [chalk, force_foam, force_sine])
def test_scenario_references_unchanged(make):
    """build_task's references at grid times over the approach, the ramp and after: the
    NumPy definitions of the quintic landing, the path and the force, bit for bit."""
    cfg = make()
    ref = cfg.reference
    p0, R0 = np.array([0.45, 0.05, 0.3]), np.eye(3)
    task = runner.build_task(cfg, p0, R0)
    n, c = runner.surface_normal(cfg), runner.model_surface_point(cfg)

    def quintic(r):
        r = np.clip(r, 0.0, 1.0)
        return r**3 * (10.0 - 15.0 * r + 6.0 * r**2)

    for t0 in (0.0, 0.2, 0.44, ref.approach_time, 0.6, 1.0, 3.7, 12.0):
        t = t0 + np.linspace(0.0, 0.3, 30)
        pos = task.references.pose.position(t)
        F = task.references.F(t)
        if ref.kind == "lissajous":
            a = runner.contact_axis(cfg)
            inplane = [i for i in range(3) if i != a]
            x_land = c - ref.approach_depth * n
            want = np.empty((30, 3))
            want[:, a] = p0[a] + quintic(t / ref.approach_time) * (x_land[a] - p0[a])
            want[:, inplane] = ref.path_at(t)
            s = np.ones(30) if ref.force_ramp_s <= 0 else quintic(
                (t - ref.approach_time) / ref.force_ramp_s)
            want_F = np.outer(s, np.concatenate([-ref.board_force * n, np.zeros(3)]))
        else:
            p_land = p0 - ((p0 - c) @ n) * n - ref.approach_depth * n
            want = p0 + quintic(t / ref.approach_time)[:, None] * (p_land - p0)
            f = ref.force_at(t)
            if ref.kind == "force" and ref.force_ramp_s > 0:
                f = f * quintic((t - ref.approach_time) / ref.force_ramp_s)
            want_F = np.outer(f, np.concatenate([n, np.zeros(3)]))
        assert np.array_equal(pos, want) and np.array_equal(F, want_F)
        # the controller's path (Reference.write): the kernels, or the closures on a ramp
        out_p, out_F = np.empty((30, 3)), np.empty((30, 6))
        task.references.pose.position.write(out_p, t)
        task.references.F.write(out_F, t)
        assert np.array_equal(out_p, want) and np.array_equal(out_F, want_F)


@pytest.mark.parametrize("make", [chalk, force_foam, force_sine, force_rigid])
def test_scenario_kernels_take_every_grid_off_the_ramps(make):
    """The compiled path is the one a run takes: its kernels accept every grid past the
    landing and the force ramp (and the sine's whole run), and decline only on a ramp."""
    cfg = make()
    ref = cfg.reference
    task = runner.build_task(cfg, np.array([0.45, 0.05, 0.3]), np.eye(3))
    end = ref.approach_time + max(ref.force_ramp_s, 0.0)
    out_p, out_F = np.empty((30, 3)), np.empty((30, 6))
    for t0 in np.arange(0.0, 6.0, 0.01):
        t = t0 + np.linspace(0.0, 0.3, 30)
        for r, out, ramps in ((task.references.pose.position, out_p, [(0.0, ref.approach_time)]),
                              (task.references.F, out_F, [(ref.approach_time, ref.force_ramp_s)]
                               if ref.kind != "force_sine" and ref.force_ramp_s > 0 else [])):
            on_ramp = any(t[-1] > a and t[0] < a + d for a, d in ramps)
            assert r.kernel(out, t, *r.args) == (not on_ramp), (cfg.name, t0)
    assert end < 6.0
