"""The replay as a video: ``quadpilot animate FOLDER --out flight.mp4|flight.gif``.

A matplotlib animation of a ``quadpilot fly`` output folder (its ``scene.json`` and
``flight.csv``, as :mod:`quadpilot.view` reads them): the 3-D scene (the hurdles, the planned
route, the track flown so far and the vehicle with its four arms at its attitude, enlarged as in
the replay) beside the altitude against time, at ``speed`` times real time and ``fps`` frames a
second.  A GIF is written by Pillow (matplotlib's own dependency); an MP4 by the ffmpeg that
``imageio-ffmpeg`` carries (the extra ``quadpilot[video]``), so nothing outside the Python
registry is needed.  The file appears whole or not at all.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from quadpilot.errors import InputError
from quadpilot.flight import thinned_rows
from quadpilot.io import atomic_write
from quadpilot.view import (
    TRACK_POINTS,
    VEHICLE_SHARE,
    read_fly_folder,
    rotations,
    scene_points,
    scene_route,
    sky_top,
    vehicle_lines,
)

FORMATS = (".gif", ".mp4")
MAX_FRAMES = 5000  # a video of more frames than this is refused (ask for a higher speed)


def _mp4_writer(fps: int) -> Any:
    try:
        import imageio_ffmpeg
    except ImportError:
        raise InputError("an MP4 needs imageio-ffmpeg (its own ffmpeg): pip install "
                         "'quadpilot[video]', or write a .gif") from None
    import matplotlib
    from matplotlib.animation import FFMpegWriter

    matplotlib.rcParams["animation.ffmpeg_path"] = imageio_ffmpeg.get_ffmpeg_exe()
    return FFMpegWriter(fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"])


def frame_times(t: np.ndarray, speed: float, fps: int) -> np.ndarray:
    """The flight's times shown by the video's frames: one every ``speed / fps`` seconds of
    flight, from the first to the last logged time (the last always shown)."""
    start, end = float(t[0]), float(t[-1])
    period = speed / fps
    times = np.arange(start, end, period) if end > start else np.array([start])
    return np.append(times, end) if times[-1] < end else times


def animate(scene: Mapping[str, Any], table: Mapping[str, np.ndarray],
            out: str | os.PathLike[str], speed: float = 5.0, fps: int = 20,
            progress: Callable[[int, int], None] | None = None) -> Path:
    """Write the video of the flight to ``out`` (.gif or .mp4); its path."""
    path = Path(out)
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        raise InputError(f"--out {path}: a video is written as .gif or .mp4, not "
                         f"{path.suffix or 'a name without a suffix'}")
    if not (math.isfinite(speed) and speed > 0.0):
        raise InputError(f"--speed must be a positive number, not {speed!r}")
    if isinstance(fps, bool) or not isinstance(fps, int) or not 1 <= fps <= 60:
        raise InputError(f"--fps must be a whole number from 1 to 60, not {fps!r}")
    if not path.parent.is_dir():
        raise InputError(f"--out {path}: no folder {path.parent} to write it in")
    writer = _mp4_writer(fps) if suffix == ".mp4" else None
    t = np.asarray(table["t"], dtype=np.float64)
    if len(t) == 0:
        raise InputError("the log has no rows: nothing to animate")
    shown = frame_times(t, speed, fps)
    if len(shown) > MAX_FRAMES:
        raise InputError(f"{len(shown)} frames at --speed {speed:g} and --fps {fps:g}: at most "
                         f"{MAX_FRAMES}; raise --speed")
    rows = np.minimum(np.searchsorted(t, shown), len(t) - 1)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    x, y, altitude = (np.asarray(table[name], dtype=np.float64) for name in ("x", "y",
                                                                            "altitude"))
    route = scene_route(scene)
    hurdles = scene.get("hurdles", [])
    every = scene_points(scene, np.column_stack([x, y, altitude]))
    low, high = every.min(axis=0), every.max(axis=0)
    span = float(max(np.ptp(every, axis=0).max(), 1.0))
    sky = sky_top(scene, float(high[2]))
    arm = max(float(scene.get("arm_length", 0.2)), VEHICLE_SHARE * span)
    turned = rotations(table, rows)
    figure = plt.figure(figsize=(10, 5.6), dpi=100)
    grid = figure.add_gridspec(2, 2, width_ratios=(1.7, 1.0), left=0.0, right=0.97,
                               bottom=0.1, top=0.9, hspace=0.35, wspace=0.12)
    axes = figure.add_subplot(grid[:, 0], projection="3d")
    attitude_axes = figure.add_subplot(grid[0, 1])
    timeline = figure.add_subplot(grid[1, 1], sharex=attitude_axes)
    for hurdle in hurdles:
        corners = np.asarray(hurdle["vertices"], dtype=np.float64)
        top = sky if hurdle.get("height") is None else float(hurdle["height"])
        ring = np.vstack([corners, corners[:1]])
        for level in (0.0, top):
            axes.plot(ring[:, 1], ring[:, 0], level, color="0.4", lw=1)
        for corner in corners:
            axes.plot([corner[1]] * 2, [corner[0]] * 2, [0.0, top], color="0.4", lw=1)
    if len(route):
        axes.plot(route[:, 1], route[:, 0], route[:, 2], "k--", lw=0.8, marker="o", ms=3,
                  label="planned route")
    flown, = axes.plot([], [], [], color="tab:blue", lw=1.5, label="flown")
    body, = axes.plot([], [], [], color="black", lw=2.5)
    nose, = axes.plot([], [], [], "o", color="red", ms=4)
    axes.set_xlim(low[1] - 0.05 * span, high[1] + 0.05 * span)
    axes.set_ylim(low[0] - 0.05 * span, high[0] + 0.05 * span)
    axes.set_zlim(0.0, max(sky, high[2]) + 0.05 * span)
    extent = [np.ptp(axes.get_xlim()), np.ptp(axes.get_ylim()), np.ptp(axes.get_zlim())]
    axes.set_box_aspect(extent)  # a metre is a metre on every axis
    axes.set_xlabel("east [m]")
    axes.set_ylabel("north [m]")
    axes.set_zlabel("altitude [m]")
    axes.legend(loc="upper left", fontsize="small")
    timeline.plot(t, altitude, color="tab:blue", lw=1)
    degrees = 180.0 / math.pi
    for label, style in (("roll", "-"), ("pitch", "--"), ("yaw", ":")):
        attitude_axes.plot(t, np.asarray(table[label], dtype=np.float64) * degrees, style,
                           lw=1, label=label)
    attitude_axes.set_ylabel("attitude [deg]")
    attitude_axes.legend(loc="upper right", fontsize="small", ncols=3)
    attitude_axes.grid(alpha=0.3)
    markers = [panel.axvline(float(t[0]), color="crimson", lw=1)
               for panel in (attitude_axes, timeline)]
    timeline.set_xlabel("time [s]")
    timeline.set_ylabel("altitude [m]")
    timeline.grid(alpha=0.3)
    title = figure.suptitle("")
    name = scene.get("name", "flight")
    track_rows = thinned_rows(len(t), TRACK_POINTS)

    def draw(k: int) -> list[Any]:
        row = int(rows[k])
        done = track_rows[track_rows <= row]
        flown.set_data_3d(y[done], x[done], altitude[done])
        east, north, up = vehicle_lines((x[row], y[row], altitude[row]), turned[k], arm)
        body.set_data_3d(np.array(east, dtype=float), np.array(north, dtype=float),
                         np.array(up, dtype=float))
        tip = turned[k] @ np.array([arm, 0.0, 0.0])
        nose.set_data_3d([y[row] + tip[1]], [x[row] + tip[0]], [altitude[row] - tip[2]])
        for marker in markers:
            marker.set_xdata([t[row], t[row]])
        title.set_text(f"{name}: t = {t[row]:6.2f} s  (×{speed:g})")
        if progress is not None:
            progress(k + 1, len(rows))
        return [flown, body, nose, *markers, title]

    animation = FuncAnimation(figure, draw, frames=len(rows), interval=1000.0 / fps,
                              blit=False)

    def write(temporary: Path) -> None:
        # the encoders choose their format by the name's suffix: written under it, then moved
        named = temporary.with_suffix(suffix)
        try:
            animation.save(str(named), writer=writer if writer is not None
                           else PillowWriter(fps=fps))
            os.replace(named, temporary)
        finally:
            named.unlink(missing_ok=True)

    try:
        return atomic_write(path, write)
    finally:
        plt.close(figure)


def animate_folder(folder: str | os.PathLike[str], out: str | os.PathLike[str],
                   speed: float = 5.0, fps: int = 20,
                   progress: Callable[[int, int], None] | None = None) -> Path:
    """The video of a ``quadpilot fly`` output folder (its ``scene.json`` and ``flight.csv``)."""
    scene, table, _ = read_fly_folder(folder)
    return animate(scene, table, out, speed, fps, progress)
