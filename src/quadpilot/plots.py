"""Figures.  matplotlib is imported here only, and only when a figure is drawn."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from quadpilot.io import atomic_write

if TYPE_CHECKING:
    from quadpilot.experiments import StepResult


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")  # files only: no screen needed
    import matplotlib.pyplot as plt

    return plt


def save_figure(figure: Any, path: str | os.PathLike[str]) -> Path:
    """Write a matplotlib figure as PNG, complete or not at all, and close it."""
    try:
        return atomic_write(path, lambda temporary: figure.savefig(temporary, format="png",
                                                                   dpi=120))
    finally:
        _pyplot().close(figure)


def _shade_saturation(axes: Any, t: np.ndarray, saturated: np.ndarray) -> None:
    flagged = saturated > 0.5
    if not np.any(flagged):
        return
    edges = np.diff(np.concatenate([[0], flagged.astype(int), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    for first, last in zip(starts, ends, strict=True):
        axes.axvspan(t[first], t[last], color="tab:red", alpha=0.15, lw=0,
                     label="saturated" if first == starts[0] else None)


def plot_step(result: StepResult, path: str | os.PathLike[str]) -> Path:
    """The step response in the style of the paper's Figs. 4–8, with its figures, and the rotor
    commands below it (saturated stretches shaded)."""
    from quadpilot.experiments import ATTITUDE_AXES, REFERENCE_COLUMN, UNITS

    plt = _pyplot()
    flight = result.flight
    angle = result.axis in ATTITUDE_AXES
    scale = math.degrees(1.0) if angle else 1.0
    unit = "deg" if angle else UNITS[result.axis]
    # position steps get a middle panel with what the outer loop asked of the inner one
    inner = {"x": "pitch", "y": "roll"}.get(result.axis)
    rows = 2 if angle else 3
    figure, panels = plt.subplots(rows, 1, figsize=(8, 6.5 if angle else 8.5), sharex=True,
                                  gridspec_kw={"height_ratios": [3, 2] if angle else [3, 2, 2]})
    top, bottom = panels[0], panels[-1]
    if inner is not None:
        middle = panels[1]
        middle.plot(flight.t, np.degrees(flight.column(f"{inner}_ref")), "k--", lw=1,
                    label=f"{inner} reference")
        middle.plot(flight.t, np.degrees(flight.column(inner)), "tab:orange", lw=1.5,
                    label=inner)
        middle.set_ylabel(f"{inner} [deg]")
        middle.grid(alpha=0.3)
        middle.legend(loc="upper right", fontsize="small")
    elif not angle:
        middle = panels[1]
        middle.plot(flight.t, flight.column("u1"), "tab:orange", lw=1.5, label="thrust u1")
        middle.axhline(flight.vehicle.mass * flight.environment.gravity, color="0.4", lw=0.8,
                       ls=":", label="weight")
        middle.set_ylabel("thrust [N]")
        middle.grid(alpha=0.3)
        middle.legend(loc="upper right", fontsize="small")
    top.plot(flight.t, flight.column(REFERENCE_COLUMN[result.axis]) * scale, "k--", lw=1,
             label="reference")
    top.plot(flight.t, result.response * scale, "tab:blue", lw=1.8, label=result.axis)
    info = result.info
    settling = "not settled" if math.isnan(info.settling_time) else f"{info.settling_time:.2f} s"
    summary = (f"rise time (10–90 %) {info.rise_time:.2f} s\n"
               f"overshoot {info.overshoot_percent:.2f} %\nsettling (2 %) {settling}\n"
               f"steady-state error {info.steady_state_error * scale:.2g} {unit}")
    top.text(0.98, 0.05, summary, transform=top.transAxes, ha="right", va="bottom",
             bbox={"boxstyle": "round", "facecolor": "white", "alpha": 0.85})
    mode = "ideal actuators" if result.ideal else "rotor limits on"
    size = result.size * scale
    top.set_title(f"Step response of {result.axis} ({size:.4g} {unit} step, {mode})")
    top.set_ylabel(f"{result.axis} [{unit}]")
    top.grid(alpha=0.3)
    top.legend(loc="upper right")
    for k in range(4):
        bottom.plot(flight.t, flight.column(f"omega{k + 1}_cmd"), lw=1, label=f"Ω{k + 1}")
    _shade_saturation(bottom, flight.t, flight.column("saturated"))
    top_speed = flight.vehicle.rotor_speed_max
    if top_speed is not None and not result.ideal:
        bottom.axhline(top_speed, color="0.4", lw=0.8, ls=":")
    bottom.set_xlabel("time [s]")
    bottom.set_ylabel("rotor command [rad/s]")
    bottom.grid(alpha=0.3)
    bottom.legend(loc="upper right", ncol=5, fontsize="small")
    figure.tight_layout()
    return save_figure(figure, path)
