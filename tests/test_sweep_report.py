"""Sweeps over a grid: paired draws across the grid's cells (issue 12, the league)."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import numpy as np
import pytest
from test_sweep import MINI

import quadpilot as qp
from quadpilot.sweep import draw_run, load_sweep, run_sweep
from quadpilot.wind import run_seed

WINDY = MINI.replace("guidance: {final_hover: 0.5}",
                     "guidance: {final_hover: 0.5}\n"
                     "environment: {wind: {speed: 3, turbulence: light}}")
# the league: two controllers, in still air and in light turbulence, on the same draws
LEAGUE = textwrap.dedent(
    """\
    scenario: mini.yaml
    runs: 3
    seed: 3
    vary:
      vehicle.mass: {normal: {mean: 0.468, std: 0.02}}
      start: {uniform: {low: [-0.3, -0.3, 0], high: [0.3, 0.3, 0]}}
      vehicle.rotor_speed_max: {uniform: {low: 700, high: 760}}  # (877 rad/s): some saturate
    grid:
      controller.preset: [paper, geometric]
      environment.wind.turbulence: [null, light]
    """
)
def _write(folder: Path, sweep: str, scenario: str = MINI) -> Path:
    (folder / "mini.yaml").write_text(scenario, encoding="utf-8")
    path = folder / "sweep.yaml"
    path.write_text(sweep, encoding="utf-8")
    return path


def test_replicate_k_of_every_grid_cell_flies_the_same_draws_and_turbulence(tmp_path: Path
                                                                              ) -> None:
    path = _write(tmp_path, LEAGUE.replace("runs: 3", "runs: 4"), WINDY)
    sweep, scenario, _ = load_sweep(path)
    base = scenario.model_dump(mode="json")
    runs = [draw_run(sweep, base, index) for index in range(16)]
    cells = [(values["controller.preset"], values["environment.wind.turbulence"])
             for _, values in runs]
    assert cells == [(preset, turbulence) for preset in ("paper", "geometric")
                     for turbulence in (None, "light") for _ in range(4)]
    for index, (data, values) in enumerate(runs):
        replicate = index % 4
        same = runs[replicate]  # replicate k of the first cell
        assert values["vehicle.mass"] == same[1]["vehicle.mass"]
        assert values["start"] == same[1]["start"]
        assert data["environment"]["wind"]["seed"] == run_seed(3, replicate)
    masses = [values["vehicle.mass"] for _, values in runs[:4]]
    starts = [tuple(values["start"]) for _, values in runs[:4]]
    seeds = [data["environment"]["wind"]["seed"] for data, _ in runs[:4]]
    assert len(set(masses)) == len(set(starts)) == len(set(seeds)) == 4  # replicates differ


def test_a_sweep_without_a_grid_draws_run_i_from_the_seed_and_i(tmp_path: Path) -> None:
    path = _write(tmp_path, "scenario: mini.yaml\nruns: 5\nseed: 9\n"
                            "vary: {vehicle.mass: {normal: {mean: 0.468, std: 0.02}}}\n", WINDY)
    sweep, scenario, _ = load_sweep(path)
    base = scenario.model_dump(mode="json")
    for index in range(5):
        data, values = draw_run(sweep, base, index)
        assert values["vehicle.mass"] == float(np.random.default_rng([9, index]).normal(0.468,
                                                                                        0.02))
        assert data["environment"]["wind"]["seed"] == run_seed(9, index)


def test_a_grid_folder_begun_before_the_draws_were_paired_is_refused(tmp_path: Path) -> None:
    path = _write(tmp_path, "scenario: mini.yaml\nruns: 1\n"
                            "vary: {vehicle.mass: {normal: {mean: 0.468, std: 0.02}}}\n"
                            "grid: {guidance.cruise_speed: [1.0, 1.5]}\n")
    out = tmp_path / "out"
    results = run_sweep(path, out)
    stamp = json.loads((out / "sweep.json").read_text())
    assert stamp["draws"] == "paired by replicate"
    del stamp["draws"]  # as sweep.json was written when every run drew its own
    (out / "sweep.json").write_text(json.dumps(stamp))
    before = results.read_bytes()
    with pytest.raises(qp.InputError, match=r"drawn another way \(each run its own draws, not "
                                            r"paired by replicate"):
        run_sweep(path, out)
    assert results.read_bytes() == before
    run_sweep(path, out, force=True)
    # without a grid both ways draw alike: such a folder is resumed
    plain = _write(tmp_path, "scenario: mini.yaml\nruns: 1\n")
    run_sweep(plain, tmp_path / "plain")
    stamp = json.loads((tmp_path / "plain" / "sweep.json").read_text())
    del stamp["draws"]
    (tmp_path / "plain" / "sweep.json").write_text(json.dumps(stamp))
    run_sweep(plain, tmp_path / "plain")
