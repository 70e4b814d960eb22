"""MP4 video of a run: the plant rendered offscreen every few control steps, with the trace the
tool has drawn on the surface while in contact (the chalk's line on the board).

::

    from mpic.scenarios import registry, runner
    from mpic.scenarios.video import VideoRecorder

    cfg = registry.chalk()
    with VideoRecorder("chalk.mp4", cfg) as video:      # 25 fps of simulated time
        log, metrics = runner.run(cfg, on_step=video)  # the hook of runner.simulate

The recorder is the closed loop's per-step hook (:func:`mpic.scenarios.runner.simulate`): every
step it notes the tool position if the true contact force along the surface normal exceeds
``metrics.contact_threshold_N``, and every ``every``-th step (``1 / (fps * mpc.dt)``, 4 at
25 fps and 10 ms) it renders a frame (:meth:`mpic.sim.plant.Plant.render`, MuJoCo's offscreen
renderer; ``MUJOCO_GL=egl`` on a headless machine) with the trace as lines 1 mm off the
surface and the time and contact force written in the corner, and hands it to ffmpeg
(imageio-ffmpeg, the ``[video]`` extra). Rendering only reads the simulation: a run gives the
same log with and without a video.
"""

from __future__ import annotations

import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from mpic._extras import require
from mpic.scenarios.config import ScenarioConfig
from mpic.scenarios.runner import surface_normal

__all__ = ["VideoError", "VideoRecorder", "default_view", "check_available", "prepare_gl",
           "VIDEO_NAME"]

#: File name of a run's video in its output folder.
VIDEO_NAME = "video.mp4"


class VideoError(RuntimeError):
    """The video cannot be made here (no offscreen OpenGL, a bad size)."""


def check_available() -> None:
    """Raise :class:`mpic._extras.MissingExtra` unless imageio and imageio-ffmpeg are
    installed (``pip install 'mpic[video]'``)."""
    require("imageio.v2", "video", "--video")
    require("imageio_ffmpeg", "video", "--video")


def prepare_gl() -> None:
    """Choose EGL for MuJoCo's offscreen rendering when nothing is set and there is no display
    (effective only before MuJoCo is imported)."""
    if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY") and (
            "mujoco" not in sys.modules and sys.platform.startswith("linux")):
        os.environ["MUJOCO_GL"] = "egl"


def default_view(cfg: ScenarioConfig) -> dict:
    """A free camera on the scenario's contact: for a horizontal surface (foam, table) from the
    robot's right, slightly above; for a wall (the board) from in front of it and to the side,
    so the tool, the surface and the trace are all in view."""
    point = np.asarray(cfg.environment.point, dtype=float)
    if cfg.environment.kind == "none":
        point = np.asarray(cfg.robot.start_position, dtype=float)
        return {"lookat": point, "distance": 1.4, "azimuth": 120.0, "elevation": -20.0}
    n = surface_normal(cfg)
    if abs(n[2]) > 0.7:  # floor-like: a side view of the tool on the surface
        return {"lookat": point + 0.08 * n, "distance": 0.9, "azimuth": 125.0,
                "elevation": -18.0}
    # wall-like: face the surface (look along -n), turned 40 deg to the side, a little above
    az = math.degrees(math.atan2(-n[1], -n[0])) - 40.0
    return {"lookat": point, "distance": 0.7, "azimuth": az, "elevation": -12.0}


class VideoRecorder:
    """The closed loop's per-step hook that writes an MP4 of the run (module docs).

    Parameters
    ----------
    path : path
        The MP4 to write (its folder is created).
    cfg : ScenarioConfig
        The run's config (control period, surface, contact threshold).
    fps : float
        Frames per second of simulated time (rounded to a whole number of control steps per
        frame; :attr:`fps` is the one used, and the video plays in real time).
    width, height : int
        Frame size [px]: even, at most 1280 x 960.
    view : mapping, optional
        The camera (:meth:`mpic.sim.plant.Plant.render`); default :func:`default_view`.
    trace : bool
        Draw the tool's path while in contact.
    overlay : bool
        Write the scenario, the time and the contact force in the top-left corner.
    """

    def __init__(self, path, cfg: ScenarioConfig, *, fps: float = 25.0, width: int = 640,
                 height: int = 480, view=None, trace: bool = True, overlay: bool = True):
        check_available()
        self._imageio = require("imageio.v2", "video", "--video")
        if not (fps > 0 and math.isfinite(fps)):
            raise VideoError(f"fps: expected a number > 0, got {fps!r}")
        for name, v, hi in (("width", width, 1280), ("height", height, 960)):
            if not (isinstance(v, int) and 16 <= v <= hi and v % 2 == 0):
                raise VideoError(f"{name}: expected an even number of pixels in [16, {hi}], "
                                 f"got {v!r}")
        self.path = Path(path)
        self.cfg = cfg
        self.every = max(1, int(round(1.0 / (fps * cfg.mpc.dt))))
        self.fps = 1.0 / (self.every * cfg.mpc.dt)
        self.width, self.height = width, height
        self.view = default_view(cfg) if view is None else view
        self.trace, self.overlay = trace, overlay
        self.frames = 0
        self.render_s = 0.0  # rendering (MuJoCo + trace) [s]
        self.write_s = 0.0  # overlay and encoding [s]
        self._n = surface_normal(cfg) if cfg.environment.kind != "none" else np.array([0.0, 0, 1])
        self._threshold = cfg.metrics.contact_threshold_N
        self._lines: list[list[np.ndarray]] = []
        self._in_contact = False
        self._writer = None
        self._font = None

    # -- the hook -----------------------------------------------------------------------------
    def __call__(self, k: int, plant, meas) -> None:
        F_n = -float(np.dot(meas.F_ext_true[:3], self._n))  # pressing into the surface [N]
        if self.trace:
            self._note(meas.p_tool, F_n)
        if (k + 1) % self.every == 0:
            self._frame(plant, meas.t, F_n)

    def _note(self, p, F_n: float) -> None:
        if F_n <= self._threshold:
            self._in_contact = False
            return
        q = np.asarray(p, dtype=float) + 1e-3 * self._n  # just off the surface
        if not self._in_contact:
            self._lines.append([q])
            self._in_contact = True
        elif np.linalg.norm(q - self._lines[-1][-1]) >= 1e-3:
            self._lines[-1].append(q)

    def _frame(self, plant, t: float, F_n: float) -> None:
        t0 = time.perf_counter()
        try:
            img = plant.render(self.width, self.height, self.view,
                               trace=[np.asarray(line) for line in self._lines if len(line) > 1],
                               trace_width=max(2.0, self.height / 120), fast=True)
        except Exception as e:  # noqa: BLE001 - no GL context, mostly
            raise VideoError(
                f"cannot render offscreen (MUJOCO_GL={os.environ.get('MUJOCO_GL', 'unset')}; "
                f"on a machine without a display set MUJOCO_GL=egl or osmesa): "
                f"{type(e).__name__}: {e}") from None
        t1 = time.perf_counter()
        if self.overlay:
            img = self._annotate(img, t, F_n)
        if self._writer is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._writer = self._imageio.get_writer(
                self.path, format="FFMPEG", mode="I", fps=self.fps, codec="libx264",
                quality=8, pixelformat="yuv420p", macro_block_size=2,
                ffmpeg_log_level="error")
        self._writer.append_data(img)
        self.frames += 1
        self.render_s += t1 - t0
        self.write_s += time.perf_counter() - t1

    def _annotate(self, img: np.ndarray, t: float, F_n: float) -> np.ndarray:
        from PIL import Image, ImageDraw, ImageFont

        if self._font is None:
            try:
                self._font = ImageFont.load_default(size=max(12, self.height // 30))
            except TypeError:  # Pillow < 10.1: the fixed bitmap font
                self._font = ImageFont.load_default()
        im = Image.fromarray(img).convert("RGBA")
        text = f"{self.cfg.name}   t = {t:5.2f} s   F = {max(F_n, 0.0):5.2f} N"
        box = Image.new("RGBA", im.size, (0, 0, 0, 0))
        draw = ImageDraw.Draw(box)
        x0, y0, x1, y1 = draw.textbbox((10, 8), text, font=self._font)
        draw.rectangle((x0 - 6, y0 - 4, x1 + 6, y1 + 4), fill=(0, 0, 0, 150))
        draw.text((10, 8), text, fill=(255, 255, 255, 255), font=self._font)
        return np.asarray(Image.alpha_composite(im, box).convert("RGB"))

    # -- the file ------------------------------------------------------------------------------
    def close(self) -> Path | None:
        """Finish the MP4; return its path (None if no frame was rendered)."""
        if self._writer is None:
            return None
        self._writer.close()
        self._writer = None
        return self.path

    def __enter__(self) -> VideoRecorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def summary(self) -> str:
        """One line: the file, the frames and the time spent per frame."""
        per = 1e3 * self.render_s / self.frames if self.frames else float("nan")
        size = self.path.stat().st_size / 1e6 if self.path.exists() else 0.0
        return (f"video: {self.path} ({self.frames} frames at {self.fps:g} fps, {size:.2f} MB; "
                f"rendering {per:.0f} ms/frame)")
