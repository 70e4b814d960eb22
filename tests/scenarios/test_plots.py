import matplotlib
import matplotlib.image as mpimg
import matplotlib.pyplot as plt
import numpy as np
import pytest

from mpic.scenarios import plots
from mpic.scenarios.config import EnvironmentConfig, ReferenceConfig, ScenarioConfig
from mpic.scenarios.metrics import make_log

FORCE = ScenarioConfig(name="force-sine", reference=ReferenceConfig(kind="force_sine"))
CHALK = ScenarioConfig(name="chalk", reference=ReferenceConfig(kind="lissajous"),
                       environment=EnvironmentConfig(kind="board", normal=(-1, 0, 0)),
                       duration=6.0)


def _force_log():
    rng = np.random.default_rng(1)
    t = np.arange(0.0, 2.0, 0.01)
    r = 5 * np.sin(np.pi * t + 0.1) - 7
    F = np.zeros((t.size, 6))
    F[:, 2] = np.maximum(r, -8.0)
    R = np.zeros((t.size, 6))
    R[:, 2] = r
    lo = np.full(6, -np.inf)
    lo[2] = -8.0
    hi = np.full(6, np.inf)
    hi[2] = 8.0
    return make_log(t, 2, F_true=F, F_est=F + rng.normal(0, 0.05, F.shape), F_ref=R,
                    F_min=lo, F_max=hi, solve_ms=rng.gamma(4, 0.05, t.size),
                    step_ms=rng.gamma(4, 0.06, t.size), fallback=np.arange(t.size) == 20)


def _chalk_log():
    t = np.arange(0.0, 6.0, 0.01)
    ref = np.zeros((t.size, 3))
    ref[:, 0] = 0.5
    ref[:, 1:] = CHALK.reference.path_at(t)
    pos = ref + 0.02 * np.exp(-t / 0.5)[:, None]
    F = np.zeros((t.size, 6))
    F[:, 0] = 5.0 + 0.3 * np.sin(t)
    R = np.zeros((t.size, 6))
    R[:, 0] = 5.0
    return make_log(t, 0, F_true=F, F_est=F, F_ref=R, tool_pos=pos, pos_ref=ref,
                    contact_normal=(-1.0, 0.0, 0.0))  # the board faces the robot


def _check_png(path, min_size=(300, 300)):
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    img = mpimg.imread(path)
    assert img.shape[0] >= min_size[0] and img.shape[1] >= min_size[1]
    assert np.std(img[..., :3]) > 0.05  # something is drawn, not a blank canvas


def test_backend_is_non_interactive():
    assert matplotlib.get_backend().lower() == "agg"


def test_force_and_solve_time_plots(tmp_path):
    log = _force_log()
    p = plots.plot_force(log, FORCE, tmp_path / "sub" / "force.png")
    assert p == tmp_path / "sub" / "force.png"
    _check_png(p)
    _check_png(plots.plot_solve_times(log, tmp_path / "solve.png"))
    # a log without any solve time (all NaN) still plots
    log2 = dict(log, solve_ms=np.full(log["t"].size, np.nan))
    _check_png(plots.plot_solve_times(log2, tmp_path / "solve2.png"))
    assert plt.get_fignums() == []  # every figure closed


def test_force_plots_draw_the_1khz_samples_when_logged(tmp_path, monkeypatch):
    log = _force_log()
    K = log["t"].size
    F1 = np.repeat(log["F_true"], 10, axis=0)
    F1[::10, 2] -= 3.0  # 1 ms spikes the 10 ms means hide
    log1 = make_log(log["t"], 2, **{k: log[k] for k in ("F_true", "F_est", "F_ref", "F_min",
                                                         "F_max")}, F_true_1k=F1)
    assert log1["t_1k"].shape == (10 * K,)
    lines = []
    real_save = plots._save

    def spy(fig, path):
        lines.extend(line.get_label() for line in fig.axes[0].get_lines())
        return real_save(fig, path)

    monkeypatch.setattr(plots, "_save", spy)
    _check_png(plots.plot_force(log1, FORCE, tmp_path / "force1k.png"))
    plots.plot_force(log, FORCE, tmp_path / "force.png")
    assert lines.count("true, every 1 ms") == 1  # drawn for the 1 kHz log only


def test_chalk_plots(tmp_path):
    log = _chalk_log()
    _check_png(plots.plot_chalk_path(log, CHALK, tmp_path / "path.png"))
    _check_png(plots.plot_chalk_series(log, CHALK, tmp_path / "series.png"))
    assert plt.get_fignums() == []


def test_plot_run_picks_figures_by_kind(tmp_path):
    f = plots.plot_run(_force_log(), FORCE, tmp_path / "f")
    assert set(f) == {"force", "solve_times"} and all(p.stat().st_size > 0 for p in f.values())
    c = plots.plot_run(_chalk_log(), CHALK, tmp_path / "c")
    assert set(c) == {"chalk_path", "chalk_series", "solve_times"}
    assert all(p.parent == tmp_path / "c" for p in c.values())


def test_plots_reject_incomplete_logs(tmp_path):
    log = _force_log()
    del log["F_est"]
    with pytest.raises(ValueError, match="F_est"):
        plots.plot_force(log, FORCE, tmp_path / "x.png")
    with pytest.raises(ValueError, match="tool_pos"):
        plots.plot_chalk_path(dict(_chalk_log(), tool_pos=np.zeros((3, 3))), CHALK,
                              tmp_path / "y.png")
    assert not (tmp_path / "x.png").exists()


@pytest.fixture
def figures(monkeypatch):
    """The figures the plot functions draw, kept open (instead of saved) for inspection."""
    kept = []
    monkeypatch.setattr(plots, "_save", lambda fig, path: kept.append(fig) or path)
    yield kept
    for fig in kept:
        plt.close(fig)


def test_solve_times_are_titled_with_the_scenario_and_spread_over_log_bins(figures, tmp_path):
    log = _force_log()
    log["solve_ms"][::50] = 8.0  # a few slow steps: a linear histogram would show two bars
    plots.plot_solve_times(log, tmp_path / "s.png", "force-sine")
    ax, axh = figures[-1].axes
    assert ax.get_title() == "force-sine: MPC computation time per 10 ms step"
    assert ax.get_yscale() == "log"
    filled = [p for p in axh.patches if p.get_width() > 0]
    assert len(filled) >= 8  # the bulk spread over many bins, the slow steps in their own


def test_force_bound_legend_names_each_bound(figures, tmp_path):
    log = _force_log()
    plots.plot_force(log, FORCE, tmp_path / "f.png")
    labels = [t.get_text() for t in figures[-1].axes[0].get_legend().get_texts()]
    assert r"force bound $F_{z} \geq -8$ N" in labels
    assert r"force bound $F_{z} \leq 8$ N" in labels and "force bounds" not in labels
    lo_only = dict(log, F_max=np.full(6, np.inf))
    plots.plot_force(lo_only, FORCE, tmp_path / "g.png")
    labels = [t.get_text() for t in figures[-1].axes[0].get_legend().get_texts()]
    assert sum(lb.startswith("force bound") for lb in labels) == 1


def test_chalk_force_panel_is_scaled_to_the_metrics_window(figures, tmp_path):
    log = _chalk_log()
    log["F_true"][25, 0] = 35.0  # the touch transient at 0.25 s
    plots.plot_chalk_series(log, CHALK, tmp_path / "c.png")
    ax = figures[-1].axes[2]
    lo, hi = ax.get_ylim()
    assert 5.3 < hi < 10 and lo <= 4.7  # the 5 N +- 0.3 N signal fills the panel
    (note,) = [t.get_text() for t in ax.texts]
    assert note.startswith("off scale: 35 N at t = 0.25 s")
