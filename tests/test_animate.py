"""``quadpilot animate``: the replay as a GIF or an MP4 (quadpilot.animate)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from quadpilot import animate, view
from quadpilot.mission import fly as fly_mission
from quadpilot.scenario import parse_scenario

HOP = """
name: hop
start: [0, 0, 0]
waypoints: [[0, 0, 2], [4, 0, 2]]
hurdles:
  - {name: post, vertices: [[2, 1.5], [2.5, 1.5], [2.5, 2], [2, 2]], height: 3}
guidance: {final_hover: 0.2}
"""


@pytest.fixture(scope="module")
def hop_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    mission = fly_mission(parse_scenario(HOP, "hop"))
    folder = tmp_path_factory.mktemp("hop")
    mission.flight.to_csv(folder / "flight.csv")
    view.write_scene(mission, folder)
    return folder


def test_the_frames_show_the_flight_at_the_speed_asked() -> None:
    t = np.arange(0.0, 10.001, 0.001)
    shown = animate.frame_times(t, speed=5.0, fps=20)
    assert np.allclose(np.diff(shown[:-1]), 0.25) and shown[0] == 0.0 and shown[-1] == 10.0
    assert len(shown) == 41


def test_a_gif_has_a_frame_for_each_time_shown_and_the_vehicle_moves(hop_folder: Path,
                                                                      tmp_path: Path) -> None:
    from PIL import Image

    out = animate.animate_folder(hop_folder, tmp_path / "hop.gif", speed=8.0, fps=5)
    t = view.read_log(hop_folder / "flight.csv")["t"]
    with Image.open(out) as image:
        frames = int(getattr(image, "n_frames", 1))  # a GIF's; not on every image kind
        assert frames == len(animate.frame_times(t, 8.0, 5))
        image.seek(0)
        first = np.asarray(image.convert("RGB"))
        image.seek(frames - 1)
        last = np.asarray(image.convert("RGB"))
    assert first.shape == (560, 1000, 3) and np.mean(first != last) > 0.001
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hop.gif"]  # nothing half-written


def test_an_mp4_is_encoded_by_imageio_ffmpegs_own_ffmpeg(hop_folder: Path,
                                                         tmp_path: Path) -> None:
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    out = animate.animate_folder(hop_folder, tmp_path / "hop.mp4", speed=8.0, fps=5)
    frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(out))
    t = view.read_log(hop_folder / "flight.csv")["t"]
    assert frames == len(animate.frame_times(t, 8.0, 5))
    assert seconds == pytest.approx(frames / 5, abs=0.21)


def run(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "COLUMNS": "200"}
    return subprocess.run([sys.executable, "-m", "quadpilot", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=300, env=env)


@pytest.mark.parametrize(("extra", "message"), [
    (["--out", "hop.avi"], "a video is written as .gif or .mp4, not .avi"),
    (["--out", "hop.gif", "--speed", "0"], "--speed must be a positive number"),
    (["--out", "hop.gif", "--fps", "90"], "--fps must be a whole number from 1 to 60"),
])
def test_bad_options_are_one_line_and_write_nothing(hop_folder: Path, tmp_path: Path,
                                                    extra: list[str], message: str) -> None:
    result = run("animate", str(hop_folder), *extra, cwd=tmp_path)
    assert result.returncode == 2 and message in result.stderr
    assert result.stderr.count("\n") == 1 and list(tmp_path.iterdir()) == []


def test_the_command_writes_a_gif(hop_folder: Path, tmp_path: Path) -> None:
    result = run("animate", str(hop_folder), "--out", "hop.gif", "--speed", "20", "--fps", "4",
                 cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "wrote hop.gif" and (tmp_path / "hop.gif").stat().st_size
