"""Videos of a run, headless (MUJOCO_GL=egl): the MP4 read back with imageio has one frame per
`every` control steps at the requested size and rate, and recording does not change the run."""

import sys

import imageio.v2 as iio
import numpy as np
import pytest

from mpic import cli
from mpic.control.events import SafetyEvent
from mpic.scenarios import runner
from mpic.scenarios.config import apply_overrides
from mpic.scenarios.registry import chalk, force_foam, force_tilted
from mpic.scenarios.video import VideoError, VideoRecorder, default_view
from mpic.sim import Plant, PlantConfig

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module", autouse=True)
def offscreen_gl():
    """tests/conftest.py chose MUJOCO_GL=egl on a headless machine; say so if it cannot work."""
    try:
        Plant(PlantConfig()).render(32, 24)
    except Exception as e:  # noqa: BLE001
        pytest.skip(f"offscreen rendering unavailable: {type(e).__name__}: {e}")

#: Wall-clock entries of a log: everything else must be bit-identical.
TIMING = ("solve_ms", "step_ms")


def _read(path):
    reader = iio.get_reader(path)
    try:
        frames = [np.asarray(f) for f in reader]
        return frames, reader.get_meta_data()
    finally:
        reader.close()


def test_frame_count_size_and_rate(tmp_path):
    cfg = apply_overrides(force_foam(), ["duration=0.5"])  # 50 control steps of 10 ms
    path = tmp_path / "v.mp4"
    with VideoRecorder(path, cfg, fps=25, width=320, height=240) as rec:
        runner.run(cfg, on_step=rec)
    assert rec.every == 4 and rec.fps == 25.0
    frames, meta = _read(path)
    assert len(frames) == rec.frames == 50 // 4
    assert all(f.shape == (240, 320, 3) and f.dtype == np.uint8 for f in frames)
    assert meta["fps"] == pytest.approx(25.0)
    assert frames[-1].std() > 10  # a picture, not a blank frame


def test_recording_does_not_change_the_run(tmp_path):
    cfg = apply_overrides(chalk(), ["duration=0.6"])
    log_a, metrics_a = runner.run(cfg)
    with VideoRecorder(tmp_path / "c.mp4", cfg, fps=50, width=160, height=120) as rec:
        log_b, metrics_b = runner.run(cfg, on_step=rec)
    assert rec.frames == 30
    overrun = int(SafetyEvent.DEADLINE_OVERRUN)  # a wall-clock report, not physics
    log_a["events"], log_b["events"] = log_a["events"] & ~overrun, log_b["events"] & ~overrun
    for k in log_a:
        if k not in TIMING:
            np.testing.assert_array_equal(log_a[k], log_b[k], err_msg=k)
    keep = [k for k in metrics_a if not k.startswith(("solve_ms", "step_ms"))]
    assert {k: metrics_a[k] for k in keep} == {k: metrics_b[k] for k in keep}


def test_chalk_trace_is_drawn(tmp_path):
    cfg = apply_overrides(chalk(), ["duration=1.5"])
    with VideoRecorder(tmp_path / "c.mp4", cfg, fps=10, width=160, height=120) as rec:
        runner.run(cfg, on_step=rec)
    points = sum(len(line) for line in rec._lines)
    assert rec._lines and points > 20  # in contact on the board, moving along the path
    assert all(abs(p[0] - (0.55 - 1e-3)) < 2e-3 for line in rec._lines for p in line)


def test_views_look_at_the_contact():
    board, foam = default_view(chalk()), default_view(force_foam())
    np.testing.assert_allclose(board["lookat"], chalk().environment.point)
    assert -90 < board["azimuth"] < 0  # in front of the board (normal -x), from the side
    assert foam["lookat"][2] > force_foam().environment.point[2]


def test_tilted_surface_uses_the_tilted_normal(tmp_path):
    """The camera and the contact-force direction follow ``environment.tilt_deg``, not the
    untilted ``environment.normal``."""
    cfg = force_tilted()
    n = cfg.environment.plane().normal
    assert np.linalg.norm(n - np.asarray(cfg.environment.normal)) > 0.1  # really tilted
    view = default_view(cfg)
    np.testing.assert_allclose(view["lookat"], np.asarray(cfg.environment.point) + 0.08 * n,
                               atol=1e-12)
    video = VideoRecorder(tmp_path / "x.mp4", cfg)
    np.testing.assert_allclose(video._n, n, atol=1e-12)


def test_bad_settings_are_errors(tmp_path):
    with pytest.raises(VideoError, match="width"):
        VideoRecorder(tmp_path / "x.mp4", force_foam(), width=641)
    with pytest.raises(VideoError, match="fps"):
        VideoRecorder(tmp_path / "x.mp4", force_foam(), fps=0)


def test_cli_run_video(tmp_path, capsys):
    out = tmp_path / "run"
    assert cli.main(["run", "force-foam", "--set", "duration=0.2", "--video", "--quiet",
                     "--out", str(out)]) == 0
    assert "video: " in capsys.readouterr().out
    frames, _ = _read(out / "video.mp4")
    assert len(frames) == 5 and frames[0].shape == (480, 640, 3)


def test_cli_video_without_imageio_names_the_extra(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # import fails
    assert cli.main(["run", "force-foam", "--video"]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "mpic[video]" in err and "Traceback" not in err
