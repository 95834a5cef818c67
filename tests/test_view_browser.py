"""The 3-D replay in a real headless browser: Debian's Chromium (``/usr/bin/chromium``) driven
by Playwright (the optional test group ``quadpilot[browser]``; .ci/run installs both).  Skipped
where either is missing.

The page is opened from the disk with every network request refused, so that it must work
offline; it must log no console error, its 3-D view must not be blank, and pressing play must
move the vehicle and the slider.  A sweep's page must load, offline and without error, and
draw its runs and histograms."""

from __future__ import annotations

import contextlib
import shutil
import textwrap
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("plotly")
sync_api = pytest.importorskip("playwright.sync_api")
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
if CHROMIUM is None:
    pytest.skip("no Chromium (Debian: apt-get install chromium)", allow_module_level=True)

from quadpilot import view  # noqa: E402
from quadpilot.mission import fly as fly_mission  # noqa: E402
from quadpilot.scenario import load_scenario  # noqa: E402

# As the machine's notes say Chromium must start here: headless, no sandbox as root, no
# background connections (refused on this closed network), WebGL in software (SwiftShader)
ARGUMENTS = ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic",
             "--no-first-run", "--disable-background-networking", "--disable-component-update",
             "--disable-sync", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]
VEHICLE = "() => document.getElementById('quadpilot-view').data.findIndex(" \
          "d => (d.name || '').startsWith('vehicle'))"


@pytest.fixture(scope="module")
def page_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    mission = fly_mission(load_scenario("paper-hurdle"))
    folder = tmp_path_factory.mktemp("replay")
    return view.write_view(view.scene_of(mission), mission.flight.table(),
                           folder / "view.html", mission.summary())


@contextlib.contextmanager
def opened(path: Path, problems: list[str], fetched: list[str]) -> Iterator[Any]:
    """The page at ``path`` in headless Chromium, drawn, with every console error and page
    error put in ``problems`` and every request off the disk refused and put in ``fetched``."""
    with sync_api.sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=ARGUMENTS)
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 900})
            page.on("console", lambda message: problems.append(message.text)
                    if message.type == "error" else None)
            page.on("pageerror", lambda error: problems.append(str(error)))

            def refuse(route: Any) -> None:  # offline: only the file itself may load
                if route.request.url.startswith("file://"):
                    route.continue_()
                else:
                    fetched.append(route.request.url)
                    route.abort()

            page.route("**/*", refuse)
            page.goto(path.as_uri())
            page.wait_for_selector("#quadpilot-view .gl-container canvas", timeout=60_000)
            page.wait_for_timeout(1000)
            yield page
        finally:
            browser.close()


def scene_is_drawn(page: Any, shot: Path) -> bool:
    """Whether the 3-D view (the left 60 % of the figure, below its title) is not blank: it
    holds many colours, most of it not the background."""
    box = page.locator("#quadpilot-view").bounding_box()
    assert box is not None
    page.screenshot(path=str(shot), clip={"x": box["x"], "y": box["y"] + 60,
                                          "width": box["width"] * 0.6,
                                          "height": box["height"] - 160})
    pixels = _pixels(shot)
    colours = np.unique(pixels.reshape(-1, pixels.shape[-1]), axis=0)
    background = np.all(pixels > 250, axis=-1).mean()
    return bool(len(colours) > 200 and background < 0.9)


def test_the_replay_loads_offline_draws_and_plays(page_path: Path, tmp_path: Path) -> None:
    problems: list[str] = []
    fetched: list[str] = []
    with opened(page_path, problems, fetched) as page:
        index = page.evaluate(VEHICLE)
        assert index >= 0

        def vehicle() -> list[float]:  # its drawn arms' east, north and up
            trace = f"document.getElementById('quadpilot-view').data[{index}]"
            return [float(value) for value in page.evaluate(
                f"() => [...{trace}.x, ...{trace}.y, ...{trace}.z]"
                ".filter(v => v !== null)")]

        assert scene_is_drawn(page, tmp_path / "scene.png")
        start = vehicle()
        slider = "() => document.getElementById('quadpilot-view').layout.sliders[0].active"
        slider_before = page.evaluate(slider)
        page.get_by_text("▶ play").click()
        page.wait_for_timeout(3000)
        page.get_by_text("❚❚ pause").click()
        moved = vehicle()
        slider_after = page.evaluate(slider)
    assert problems == [] and fetched == []
    assert slider_before == 0 and slider_after > 0
    assert len(moved) == len(start) and not np.allclose(moved, start)


def _pixels(path: Path) -> np.ndarray:
    """The screenshot's RGB pixels (matplotlib reads PNG with no other library)."""
    import matplotlib.image

    image = np.asarray(matplotlib.image.imread(str(path)))
    return np.asarray(np.round(image[..., :3] * 255), dtype=np.int64)


SWEEP = textwrap.dedent(
    """\
    scenario: paper-hurdle
    runs: 3
    seed: 2
    vary:
      start: {uniform: {low: [-1, -1, 0], high: [1, 1, 0]}}
    grid:
      guidance.max_cross_track: [5.0, 0.0001]
    """
)


def test_a_sweeps_page_loads_offline_and_draws_its_runs(tmp_path: Path) -> None:
    from quadpilot.sweep import run_sweep

    (tmp_path / "sweep.yaml").write_text(SWEEP, encoding="utf-8")
    out = run_sweep(tmp_path / "sweep.yaml", tmp_path / "out", workers=1).parent
    page_path = view.view_folder(out)
    problems: list[str] = []
    fetched: list[str] = []
    with opened(page_path, problems, fetched) as page:
        assert scene_is_drawn(page, tmp_path / "scene.png")
        names = page.evaluate("() => document.getElementById('quadpilot-view').data"
                              ".map(d => d.name || d.type)")
        bars = page.locator("#quadpilot-view .barlayer .point").count()  # histogram bars
    assert problems == [] and fetched == []
    assert "completed (3)" in names and "off_track (3)" in names
    assert bars > 0
