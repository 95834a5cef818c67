"""Measures of a flight: step-response figures now, tracking and clearance as the project grows."""

from __future__ import annotations

import itertools
import math
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    from quadpilot.flight import Flight


@dataclass(frozen=True)
class StepInfo:
    """Figures of a step response, times in s from the step.

    ``rise_time``: from 10 % to 90 % of the step.  ``overshoot_percent``: how far past the target
    the response went, in % of the step (0 if never).  ``settling_time``: when the response
    entered the band of ±``band`` of the step around the target for good (NaN if it never did
    within the record).  ``steady_state_error``: |final value − target|, in the response's units.
    """

    initial: float
    target: float
    rise_time: float
    overshoot_percent: float
    settling_time: float
    steady_state_error: float
    peak: float
    peak_time: float
    band: float

    def as_dict(self) -> dict[str, float | None]:
        """The figures as JSON-ready numbers (NaN becomes None)."""
        return {key: (None if isinstance(value, float) and math.isnan(value) else value)
                for key, value in asdict(self).items()}


def _first_crossing(t: np.ndarray, progress: np.ndarray, level: float) -> float:
    """The first time ``progress`` reaches ``level``, interpolated between samples."""
    above = np.flatnonzero(progress >= level)
    if above.size == 0:
        return math.nan
    i = int(above[0])
    if i == 0:
        return float(t[0])
    fraction = (level - progress[i - 1]) / (progress[i] - progress[i - 1])
    return float(t[i - 1] + fraction * (t[i] - t[i - 1]))


def step_info(
    t: ArrayLike,
    response: ArrayLike,
    target: float,
    initial: float | None = None,
    step_time: float | None = None,
    band: float = 0.02,
) -> StepInfo:
    """Rise time, overshoot, settling time and steady-state error of a step response.

    ``response`` is sampled at times ``t``; the step from ``initial`` (default: the first sample)
    to ``target`` happens at ``step_time`` (default: the first time).  Crossing times are
    interpolated linearly between samples.
    """
    times = np.asarray(t, dtype=np.float64)
    values = np.asarray(response, dtype=np.float64)
    if times.ndim != 1 or times.shape != values.shape or times.size < 2:
        raise ValueError("step_info: t and response must be 1-D arrays of the same length ≥ 2")
    start = float(times[0]) if step_time is None else float(step_time)
    keep = times >= start
    times = times[keep] - start
    values = values[keep]
    initial_value = float(values[0]) if initial is None else float(initial)
    size = target - initial_value
    if size == 0.0:
        raise ValueError("step_info: the step has zero size")
    progress = (values - initial_value) / size  # 0 at the start, 1 on target

    rise_time = _first_crossing(times, progress, 0.9) - _first_crossing(times, progress, 0.1)
    peak_index = int(np.argmax(progress))
    overshoot = max(0.0, float(progress[peak_index]) - 1.0) * 100.0

    outside = np.flatnonzero(np.abs(progress - 1.0) > band)
    if outside.size == 0:
        settling_time = 0.0
    elif outside[-1] == progress.size - 1:
        settling_time = math.nan  # still outside the band at the end of the record
    else:
        i = int(outside[-1])
        # interpolate where |progress − 1| comes down through the band
        error_before = abs(progress[i] - 1.0)
        error_after = abs(progress[i + 1] - 1.0)
        fraction = (error_before - band) / (error_before - error_after)
        settling_time = float(times[i] + fraction * (times[i + 1] - times[i]))

    return StepInfo(
        initial=initial_value,
        target=float(target),
        rise_time=float(rise_time),
        overshoot_percent=overshoot,
        settling_time=settling_time,
        steady_state_error=abs(float(values[-1]) - target),
        peak=float(values[peak_index]),
        peak_time=float(times[peak_index]),
        band=band,
    )


def distance_to_polyline(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """The distance (m) from each of ``points`` (n, d) to the polyline through ``vertices``
    (m, d), in as many dimensions as the arrays have columns."""
    points = np.asarray(points, dtype=np.float64)
    vertices = np.asarray(vertices, dtype=np.float64)
    best = np.full(points.shape[0], np.inf)
    if vertices.shape[0] == 1:
        return np.asarray(np.linalg.norm(points - vertices[0], axis=1))
    for start, end in itertools.pairwise(vertices):
        along = end - start
        length2 = float(along @ along)
        if length2 == 0.0:
            nearest = np.broadcast_to(start, points.shape)
        else:
            fraction = np.clip((points - start) @ along / length2, 0.0, 1.0)
            nearest = start + fraction[:, None] * along
        np.minimum(best, np.linalg.norm(points - nearest, axis=1), out=best)
    return best


def hurdle_clearance(flight: Flight) -> np.ndarray:
    """Per sample, the smallest horizontal distance (m) from the vehicle to any hurdle it is not
    above (negative inside one); +inf with no hurdle around."""
    import shapely

    assert flight.mission is not None
    hurdles = flight.mission.scenario.hurdles
    x = flight.states[:, 0]
    y = flight.states[:, 1]
    clearance = np.full(len(flight), np.inf)
    altitude = flight.altitude
    for hurdle in hurdles:
        polygon = hurdle.polygon()
        distance = shapely.distance(polygon.exterior, shapely.points(x, y))
        inside = shapely.contains_xy(polygon, x, y)
        signed = np.where(inside, -distance, distance)
        if hurdle.height is not None:
            signed = np.where(altitude < hurdle.height, signed, np.inf)
        clearance = np.minimum(clearance, signed)
    return clearance


def mission_summary(flight: Flight) -> dict[str, Any]:
    """The figures of a mission flight, as written to ``summary.json``.

    Cross-track distances are measured in 3-D from the flown track to the planned legs (from the
    start through every waypoint in order, with any detour the avoider inserted), over the whole
    flight.
    ``min_clearance_m`` is the smallest horizontal distance from the track to a hurdle it is not
    above (negative if inside one), None without hurdles.
    """
    if flight.mission is None:
        raise ValueError("summary() needs a mission flight (from quadpilot.fly)")
    mission = flight.mission
    scenario = mission.scenario
    track = np.column_stack([flight.states[:, 0], flight.states[:, 1], flight.altitude])
    if mission.legs:
        cross_track = np.min([distance_to_polyline(track, np.array(leg)) for leg in mission.legs],
                             axis=0)
    else:
        route = np.array([scenario.start, *scenario.waypoints], dtype=np.float64)
        cross_track = distance_to_polyline(track, route)
    steps = np.diff(track, axis=0)
    tilt = np.degrees(np.arccos(np.clip(np.cos(flight.states[:, 9]) * np.cos(flight.states[:, 10]),
                                        -1.0, 1.0)))
    saturated = flight.channels.get("saturated")
    summary: dict[str, Any] = {
        "scenario": scenario.name,
        "status": flight.status,
        "reason": flight.message or None,
        "reached_all_waypoints": len(mission.reached_times) == len(scenario.waypoints),
        "waypoints_reached": len(mission.reached_times),
        "waypoints": len(scenario.waypoints),
        "flight_time_s": float(mission.finished_at if mission.finished_at is not None
                               else flight.t[-1]),
        "simulated_time_s": float(flight.t[-1]),
        "path_length_m": float(np.sum(np.linalg.norm(steps, axis=1))),
        "rms_cross_track_m": float(np.sqrt(np.mean(cross_track**2))),
        "max_cross_track_m": float(cross_track.max()),
        "max_tilt_deg": float(tilt.max()),
        "saturated_fraction": float(np.mean(saturated > 0.5)) if saturated is not None else 0.0,
        "collided": False,
        "min_clearance_m": None,
        "detections": len(mission.detections),
        "inserted_waypoints": len(mission.inserted),
        "reference_length_m": mission.reference_length_m,
        "path_ratio": None,
        "wall_time_s": mission.wall_time_s,
    }
    if mission.reference_length_m and mission.reached_times:
        # the horizontal track from reaching the first waypoint to reaching the last
        end = mission.reached_times[-1] if summary["reached_all_waypoints"] else flight.t[-1]
        span = (flight.t >= mission.reached_times[0]) & (flight.t <= end)
        horizontal = np.diff(track[span, :2], axis=0)
        flown = float(np.sum(np.linalg.norm(horizontal, axis=1)))
        summary["path_ratio"] = flown / mission.reference_length_m
    if scenario.hurdles:
        clearance = hurdle_clearance(flight)
        finite_clearance = clearance[np.isfinite(clearance)]
        if finite_clearance.size:
            summary["min_clearance_m"] = float(finite_clearance.min())
            summary["collided"] = bool(finite_clearance.min() < 0.0)
    return summary
