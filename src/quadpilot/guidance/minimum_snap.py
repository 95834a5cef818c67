"""Minimum-snap trajectories through waypoints (Mellinger & Kumar 2011; the unconstrained QP of
Richter, Bry & Roy 2013), with segment times fitted to speed, acceleration, tilt and yaw-rate
limits and points inserted until a caller's clearance test passes.

Frame: x north, y east, altitude UP (m), and yaw (rad) as a fourth axis solved the same way with
the same segment times.  The caller converts to its NED kernel.

Each segment i is, per axis, a 7th-degree polynomial in the normalised time
τ = (t − start_i) / T_i ∈ [0, 1].  The unknowns of the joint problem are the value, velocity,
acceleration and jerk at every joint, shared by the two segments that meet there (so the
trajectory is continuous to the jerk by construction).  A segment's eight coefficients follow
from its two joints' (Hermite interpolation), and its snap cost
∫ (d⁴p/dt⁴)² dt = T_i⁻⁷ ∫₀¹ (d⁴p/dτ⁴)² dτ is a quadratic form in them.  Minimising the sum over
the derivatives that are not fixed (Richter et al.'s unconstrained form: the fixed ones are the
given values and the ends' rest) is one sparse symmetric positive-definite solve.  The optimum is
continuous to the 6th derivative at every joint (the natural conditions of the variational
problem, integrating by parts, make the jumps of the 4th, 5th and 6th derivatives vanish, and of
the 7th too where the value is free), so it is also the optimum among trajectories constrained
to be continuous to the snap.
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import shapely

__all__ = ["Trajectory", "plan", "solve", "thinned"]

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
ClearanceTest = Callable[[FloatArray], npt.NDArray[np.bool_]]

DEGREE = 7
COEFFICIENT_COUNT = DEGREE + 1
AXIS_COUNT = 4  # x, y, altitude, yaw
YAW = 3
SHARED_ORDERS = 4  # value, velocity, acceleration and jerk: the unknowns at each joint

# Time allocation.
ALLOCATION_ITERATIONS = 30  # reshaping passes at most before rounding to the quantum
BINDING = 0.97  # a segment whose binding limit is used to this fraction or more is done
FIRST_STEP = 0.5  # a segment's time is first multiplied by (its limit ratio) ** this
SMALLEST_STEP = 1.0 / 32.0  # ... and the exponent halved on failure until below this
IMPROVEMENT = 1e-4  # a reshaping is kept when it shortens the total by this fraction
LENGTHEN_ROUNDS = 40  # passes that lengthen rounded segments that still break a limit
LENGTHEN_STEP = 1.25  # the most a segment is lengthened by in one of the first half of them
ITERATION_SAMPLES = 24  # samples per segment (intervals) while reshaping
CHECK_SAMPLES = 64  # samples per segment (intervals) for the final check, at least for clearance
POLISH_STEPS = 8  # Newton steps refining each sampled peak in the final check
SMALLEST_RATIO = 1e-3  # limit ratios are taken as at least this when reshaping
REFINE_ITERATIONS = 100  # SLSQP iterations at most when refining the reshaped times
REFINE_RANGE = 3.0  # ... each time kept within e**±this of the reshaped one
UNIFORM_ROUNDS = 8  # roundings of the refined times, each scaled by the worst exact factor
CORRIDOR_SHARE = 0.9  # ... and the refined curve kept within this share of the corridor (rounding
#                       the times to whole quanta moves it a little)
SAME_POINT = 1e-9  # m and rad: consecutive points this close are one point
SPLIT_SEGMENTS = 48  # the most segments splitting long chords may make of a route


def _falling_factorial(power: int, order: int) -> float:
    """The factor of τ**(power − order) in the order-th derivative of τ**power."""
    return float(math.perm(power, order))


def _boundary_matrix() -> FloatArray:
    """Rows: the τ-derivatives of orders 0–3 at τ = 0, then at τ = 1; columns: the monomials."""
    matrix = np.zeros((2 * SHARED_ORDERS, COEFFICIENT_COUNT))
    for order in range(SHARED_ORDERS):
        for power in range(COEFFICIENT_COUNT):
            factor = _falling_factorial(power, order)
            if power == order:
                matrix[order, power] = factor
            matrix[SHARED_ORDERS + order, power] = factor
    return matrix


def _snap_gram() -> FloatArray:
    """∫₀¹ (d⁴/dτ⁴ τ**j)(d⁴/dτ⁴ τ**l) dτ for monomials j, l (the cost's Hessian / 2)."""
    gram = np.zeros((COEFFICIENT_COUNT, COEFFICIENT_COUNT))
    for j in range(4, COEFFICIENT_COUNT):
        for k in range(4, COEFFICIENT_COUNT):
            gram[j, k] = _falling_factorial(j, 4) * _falling_factorial(k, 4) / (j + k - 7)
    return gram


# Coefficients of one segment from its ends' τ-derivatives (orders 0–3 at τ = 0, then τ = 1).
# Its entries are multiples of 1/6 (the 1/n! of the τ = 0 end): rounded to them, the value and
# the rest at a segment's start carry over exactly.
_COEFFICIENTS_FROM_ENDS: FloatArray = np.asarray(
    np.round(6.0 * np.linalg.inv(_boundary_matrix())) / 6.0, dtype=np.float64)
# The segment's snap cost (in τ) as a quadratic form in its ends' τ-derivatives.
_END_GRAM: FloatArray = _COEFFICIENTS_FROM_ENDS.T @ _snap_gram() @ _COEFFICIENTS_FROM_ENDS
_END_GRAM = 0.5 * (_END_GRAM + _END_GRAM.T)
# _DERIVATIVE_FACTORS[n][p]: the factor of τ**p in the n-th τ-derivative of τ**(p + n).
_DERIVATIVE_FACTORS = [
    np.array([_falling_factorial(power + order, order)
              for power in range(COEFFICIENT_COUNT - order)])
    for order in range(COEFFICIENT_COUNT)
]
# Where each entry of a segment's 8×8 block goes, relative to the segment's first unknown.
_BLOCK_ROWS, _BLOCK_COLUMNS = np.meshgrid(
    np.arange(2 * SHARED_ORDERS), np.arange(2 * SHARED_ORDERS), indexing="ij"
)


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A piecewise 7th-degree polynomial trajectory in x, y, altitude (m) and yaw (rad).

    ``points`` (M+1, 4): the joints (yaw as solved where it was free); ``durations`` (M,): each
    segment's time, s; ``coefficients`` (M, 4, 8): segment i, axis k,
    value(t) = Σ_j coefficients[i, k, j] τ**j with τ = (t − starts[i]) / durations[i].
    """

    points: FloatArray
    durations: FloatArray
    coefficients: FloatArray

    def __post_init__(self) -> None:
        points = np.array(self.points, dtype=np.float64)
        durations = np.array(self.durations, dtype=np.float64)
        coefficients = np.array(self.coefficients, dtype=np.float64)
        segments = durations.shape[0] if durations.ndim == 1 else -1
        if segments < 1:
            raise ValueError(f"durations must be a non-empty 1-D array, not shape "
                             f"{durations.shape}")
        if points.shape != (segments + 1, AXIS_COUNT):
            raise ValueError(f"points must have shape ({segments + 1}, 4) for {segments} "
                             f"segments, not {points.shape}")
        if coefficients.shape != (segments, AXIS_COUNT, COEFFICIENT_COUNT):
            raise ValueError(f"coefficients must have shape ({segments}, 4, 8), not "
                             f"{coefficients.shape}")
        if not (np.all(np.isfinite(durations)) and np.all(durations > 0.0)):
            raise ValueError("every duration must be finite and positive")
        for array in (points, durations, coefficients):
            array.setflags(write=False)
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "durations", durations)
        object.__setattr__(self, "coefficients", coefficients)

    @property
    def starts(self) -> FloatArray:
        """(M,) start time of each segment, s (the first is 0)."""
        ends = np.cumsum(self.durations)
        return np.concatenate(([0.0], ends[:-1]))

    @property
    def duration(self) -> float:
        """The total time, s."""
        return float(np.cumsum(self.durations)[-1])

    def evaluate(self, t: npt.ArrayLike, derivative: int = 0) -> FloatArray:
        """(n, 4) values (or the derivative-th time derivative, in SI per s**derivative) at
        times t (clamped to [0, duration]); at a joint time, the later segment."""
        if isinstance(derivative, bool) or not isinstance(derivative, int | np.integer):
            raise ValueError(f"derivative must be an integer, not {derivative!r}")
        if derivative < 0:
            raise ValueError(f"derivative must be 0 or more, not {derivative}")
        times = np.asarray(t, dtype=np.float64).reshape(-1)
        if not np.all(np.isfinite(times)):
            raise ValueError("times must be finite")
        times = np.clip(times, 0.0, self.duration)
        starts = self.starts
        segment = np.clip(np.searchsorted(starts, times, side="right") - 1, 0,
                          len(self.durations) - 1)
        tau = (times - starts[segment]) / self.durations[segment]
        return _evaluate_segments(self.coefficients, self.durations, segment, tau,
                                  int(derivative))


def _evaluate_segments(coefficients: FloatArray, durations: FloatArray,
                       segment: npt.NDArray[np.intp], tau: FloatArray,
                       derivative: int) -> FloatArray:
    """(n, 4) derivative-th time derivatives at normalised times tau of the given segments."""
    if derivative > DEGREE:
        return np.zeros((len(tau), AXIS_COUNT))
    powers = np.arange(COEFFICIENT_COUNT - derivative)
    basis = tau[:, None] ** powers * _DERIVATIVE_FACTORS[derivative]  # (n, 8 − derivative)
    values = np.einsum("nj,nkj->nk", basis, coefficients[segment][:, :, derivative:])
    return np.asarray(values / durations[segment, None] ** derivative, dtype=np.float64)


def _checked_route(points: npt.ArrayLike) -> FloatArray:
    route = np.array(points, dtype=np.float64)
    if route.ndim != 2 or route.shape[1] != AXIS_COUNT or route.shape[0] < 2:
        raise ValueError(f"points must have shape (N+1, 4) with N >= 1 (x, y, altitude, yaw), "
                         f"not {route.shape}")
    if not np.all(np.isfinite(route[:, :YAW])):
        raise ValueError("points' x, y and altitude must be finite")
    if np.any(np.isinf(route[:, YAW])):
        raise ValueError("points' yaw must be finite, or NaN (free) at interior points")
    if np.isnan(route[0, YAW]) or np.isnan(route[-1, YAW]):
        raise ValueError("the first and last points' yaw must be given (NaN is free only at "
                         "interior points)")
    return route


def _checked_durations(durations: npt.ArrayLike, segments: int) -> FloatArray:
    times = np.array(durations, dtype=np.float64)
    if times.shape != (segments,):
        raise ValueError(f"durations must have shape ({segments},) for {segments + 1} points, "
                         f"not {times.shape}")
    if not (np.all(np.isfinite(times)) and np.all(times > 0.0)):
        raise ValueError("every duration must be finite and positive")
    return times


def solve(points: npt.ArrayLike, durations: npt.ArrayLike) -> FloatArray:
    """Coefficients (M, 4, 8) of the minimum-snap trajectory through points (M+1, 4) with the
    given segment durations (M,): at rest at both ends (velocity, acceleration and jerk zero,
    all four axes), through every point, continuous to snap (4th derivative) at every interior
    joint (the optimum is in fact continuous to the 6th).  A NaN in a point's yaw column
    (interior points only) leaves that joint's yaw free (optimised).  The two end points must
    have finite yaw.  Raise ValueError on bad shapes / non-positive durations."""
    route = _checked_route(points)
    times = _checked_durations(durations, route.shape[0] - 1)
    return _System(route).solve(times)


class _Group:
    """The equations for the free unknowns of some axes that share which unknowns are free
    (the position axes always; yaw too unless one of its joints is free): their
    compressed-column pattern, built once, and where each number comes from."""

    def __init__(self, free: BoolArray, rows: npt.NDArray[np.intp],
                 columns: npt.NDArray[np.intp], axes: list[int]) -> None:
        self.axes = axes
        self.free = np.nonzero(free)[0]
        count = self.free.size
        self.count = count
        number = np.full(free.size, -1)
        number[free] = np.arange(count)
        row_free = number[rows]
        column_free = number[columns]
        entry = np.arange(rows.size)
        both = (row_free >= 0) & (column_free >= 0)
        coupling = (row_free >= 0) & (column_free < 0)
        self.sources = entry[both]
        self.coupling_sources = entry[coupling]
        self.coupling_rows = row_free[coupling]
        self.coupling_columns = columns[coupling]
        # Entries of two segments at one joint are summed into one place.
        width = max(count, 1)
        unique, inverse = np.unique(column_free[both] * width + row_free[both],
                                    return_inverse=True)
        self.targets = inverse.reshape(-1)
        self.entry_rows = unique % width
        self.entry_columns = unique // width
        self.indices = self.entry_rows.astype(np.int32)
        self.indptr = np.searchsorted(self.entry_columns, np.arange(count + 1)).astype(np.int32)
        self.diagonal = np.nonzero(self.entry_rows == self.entry_columns)[0]

    def solve(self, blocks: FloatArray, known: FloatArray) -> FloatArray:
        """(free, axes): the free unknowns minimising the cost with the others at known
        (unknown, axis): K_ff x_f = −K_fk x_k, Jacobi-scaled, by SuperLU."""
        data = np.bincount(self.targets, weights=blocks[self.sources],
                           minlength=self.indices.size)
        # Jacobi scaling: the unknowns' scales differ by powers of the durations.
        jacobi = 1.0 / np.sqrt(data[self.diagonal])
        data *= jacobi[self.entry_rows] * jacobi[self.entry_columns]
        coupling = blocks[self.coupling_sources]
        right_side = np.empty((self.count, len(self.axes)))
        for column, axis in enumerate(self.axes):
            right_side[:, column] = -np.bincount(
                self.coupling_rows, weights=coupling * known[self.coupling_columns, axis],
                minlength=self.count) * jacobi
        import scipy.sparse  # here, not at import: scipy costs 0.5 s, and most flights
        import scipy.sparse.linalg  # plan no minimum-snap trajectory

        matrix = scipy.sparse.csc_matrix((data, self.indices, self.indptr),
                                         shape=(self.count, self.count))
        scaled = np.asarray(scipy.sparse.linalg.spsolve(matrix, right_side,
                                                        permc_spec="NATURAL"),
                            dtype=np.float64)
        solution = scaled.reshape(self.count, len(self.axes)) * jacobi[:, None]
        if not np.all(np.isfinite(solution)):
            raise ArithmeticError("the minimum-snap system could not be solved")
        return solution


class _System:
    """The minimum-snap problem of one route, for any segment durations: which joint
    derivatives are known (and their values) and the equations for the others, set up once so
    that each solve only fills in numbers.

    The unknowns of each axis are the physical derivatives (orders 0–3) at every joint,
    numbered joint × 4 + order; in that order the equations are banded (each segment couples
    its two joints only), so SuperLU needs no reordering.
    """

    def __init__(self, route: FloatArray) -> None:
        segments = route.shape[0] - 1
        joints = segments + 1
        unknowns = SHARED_ORDERS * joints
        self.segments = segments
        # Solved relative to the first point: the snap does not see an offset, and the
        # right-hand side then does not cancel large coordinates.
        self.origin = route[0].copy()
        relative = route - self.origin
        known = np.zeros((unknowns, AXIS_COUNT))
        fixed = np.zeros((unknowns, AXIS_COUNT), dtype=bool)
        value_index = SHARED_ORDERS * np.arange(joints)
        known[value_index] = np.nan_to_num(relative, nan=0.0)
        fixed[value_index] = ~np.isnan(relative)
        fixed[:SHARED_ORDERS] = True  # the start at rest
        fixed[-SHARED_ORDERS:] = True  # the end at rest
        self.known = known

        # Entries of every segment's 8×8 block (segment-major, as the blocks are raveled).
        first = SHARED_ORDERS * np.arange(segments)[:, None, None]
        rows = np.broadcast_to(first + _BLOCK_ROWS, (segments, 8, 8)).ravel()
        columns = np.broadcast_to(first + _BLOCK_COLUMNS, (segments, 8, 8)).ravel()
        if np.array_equal(fixed[:, YAW], fixed[:, 0]):
            axis_groups = [[0, 1, 2, YAW]]
        else:
            axis_groups = [[0, 1, 2], [YAW]]
        self.groups = [_Group(~fixed[:, axes[0]], rows, columns, axes) for axes in axis_groups]

    def solve(self, durations: FloatArray) -> FloatArray:
        """Coefficients (M, 4, 8) for these segment durations."""
        # Each segment's cost as a quadratic form in its joints' physical derivatives
        # d_n = T**−n (d/dτ)**n p, scaled by T**−7 (see the module docstring).
        powers = durations[:, None] ** np.arange(SHARED_ORDERS)
        scale = np.concatenate([powers, powers], axis=1)
        blocks = (_END_GRAM[None] * scale[:, :, None] * scale[:, None, :]
                  / durations[:, None, None] ** DEGREE).ravel()
        derivatives = self.known.copy()  # (unknown, axis)
        for group in self.groups:
            if group.count:
                derivatives[np.ix_(group.free, np.array(group.axes))] = group.solve(blocks,
                                                                               self.known)

        joint_derivatives = derivatives.reshape(self.segments + 1, SHARED_ORDERS, AXIS_COUNT)
        joint_derivatives = joint_derivatives.transpose(0, 2, 1)  # (joint, axis, order)
        # τ-derivatives at each segment's two ends, then its coefficients.
        ends = np.concatenate([joint_derivatives[:-1] * powers[:, None, :],
                               joint_derivatives[1:] * powers[:, None, :]], axis=2)
        coefficients = ends @ _COEFFICIENTS_FROM_ENDS.T
        coefficients[:, :, 0] += self.origin
        return np.asarray(coefficients, dtype=np.float64)


@dataclass(frozen=True)
class _Limits:
    speed: float
    acceleration: float
    max_tilt: float
    tan_tilt: float
    gravity: float
    yaw_rate: float


def _positive(name: str, value: float) -> float:
    number = float(value)
    if not (math.isfinite(number) and number > 0.0):
        raise ValueError(f"{name} must be finite and positive, not {value!r}")
    return number


def _merged(route: FloatArray) -> FloatArray:
    """The route without repeated points: a point at the same place as the one before and with
    the same yaw (or a free one) is dropped, keeping a given yaw over a free one."""
    kept = [route[0].copy()]
    for point in route[1:]:
        last = kept[-1]
        same_place = bool(np.all(np.abs(point[:YAW] - last[:YAW]) <= SAME_POINT))
        yaw_free = bool(np.isnan(point[YAW]) or np.isnan(last[YAW]))
        if same_place and (yaw_free or abs(point[YAW] - last[YAW]) <= SAME_POINT):
            if np.isnan(last[YAW]):
                last[YAW] = point[YAW]
            continue
        kept.append(point.copy())
    return np.array(kept)


def _initial_durations(route: FloatArray, limits: _Limits) -> FloatArray:
    """The first guess at the times' proportions: each leg at the speed limit, or its yaw
    change at the yaw-rate limit, plus the time to reach the speed limit on the first leg and
    to stop on the last.  (Only the proportions matter: the whole is then scaled to the
    limits.)"""
    chords = np.linalg.norm(np.diff(route[:, :YAW], axis=0), axis=1)
    turns = np.nan_to_num(np.abs(np.diff(route[:, YAW])), nan=0.0)
    times = np.maximum(chords / limits.speed, turns / limits.yaw_rate)
    speed_up = limits.speed / limits.acceleration
    times[0] += speed_up
    times[-1] += speed_up
    # A free-yaw point at the same place as the one before (only inserted midpoints of turns
    # in place are) still needs some time.
    return np.asarray(np.maximum(times, 1e-3 * times.max()), dtype=np.float64)


def _sample_grid(intervals: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Normalised sample times 0…1 and the 1st and 2nd τ-derivatives of the monomials there."""
    tau = np.linspace(0.0, 1.0, intervals + 1)
    first = np.zeros((tau.size, COEFFICIENT_COUNT))
    second = np.zeros((tau.size, COEFFICIENT_COUNT))
    for power in range(1, COEFFICIENT_COUNT):
        first[:, power] = power * tau ** (power - 1)
        if power >= 2:
            second[:, power] = power * (power - 1) * tau ** (power - 2)
    return tau, first, second


_ITERATION_GRID = _sample_grid(ITERATION_SAMPLES)

# The limited quantities, each as a function whose per-segment maximum F gives the factor
# α = (F / limit_term) ** exponent by which ALL the times would have to be multiplied for the
# segment to just meet that limit (exactly: velocities go as 1/α, accelerations as 1/α²):
#   speed:        F = |v|²,               α = √F / speed
#   acceleration: F = |a|²,               α = (√F / acceleration) ** ½
#   tilt:         F = |a_h| − tan θ a_z,  α = (max(F, 0) / (tan θ g)) ** ½
#                 (atan2(|a_h|/α², g + a_z/α²) ≤ θ  ⇔  |a_h| − tan θ a_z ≤ tan θ g α²)
#   yaw rate:     F = ψ'²,                α = √F / yaw_rate
QUANTITY_COUNT = 4


def _factors(peaks: FloatArray, limits: _Limits) -> FloatArray:
    """(M, 4) scale factors α from (M, 4) peaks F (see above)."""
    return np.stack([
        np.sqrt(peaks[:, 0]) / limits.speed,
        np.sqrt(np.sqrt(peaks[:, 1]) / limits.acceleration),
        np.sqrt(np.maximum(peaks[:, 2], 0.0) / (limits.tan_tilt * limits.gravity)),
        np.sqrt(peaks[:, 3]) / limits.yaw_rate,
    ], axis=1)


def _sampled_factors(coefficients: FloatArray, durations: FloatArray,
                     limits: _Limits) -> FloatArray:
    """(M,) per segment, the scale factor of its most binding limit on the iteration
    samples."""
    _, first, second = _ITERATION_GRID
    velocity = np.einsum("sj,mkj->msk", first, coefficients) / durations[:, None, None]
    acceleration = np.einsum("sj,mkj->msk", second, coefficients[:, :YAW]) / (
        durations[:, None, None] ** 2
    )
    peaks = np.stack([
        np.einsum("msk,msk->ms", velocity[:, :, :YAW], velocity[:, :, :YAW]).max(axis=1),
        np.einsum("msk,msk->ms", acceleration, acceleration).max(axis=1),
        (np.hypot(acceleration[:, :, 0], acceleration[:, :, 1])
         - limits.tan_tilt * acceleration[:, :, 2]).max(axis=1),
        (velocity[:, :, YAW] ** 2).max(axis=1),
    ], axis=1)
    return np.asarray(_factors(peaks, limits).max(axis=1), dtype=np.float64)


def _derivatives(coefficients: FloatArray, durations: FloatArray,
                 tau: FloatArray) -> FloatArray:
    """(4, n, 4): the 1st to 4th time derivatives at normalised times tau of n segments, given
    by their coefficients (n, 4, 8) and durations (n,)."""
    powers = np.cumprod(np.concatenate([np.ones((tau.size, 1)),
                                        np.repeat(tau[:, None], DEGREE, axis=1)], axis=1),
                        axis=1)  # (n, 8): τ**0 … τ**7
    values = np.empty((4, tau.size, AXIS_COUNT))
    for order in range(1, 5):
        basis = powers[:, : COEFFICIENT_COUNT - order] * _DERIVATIVE_FACTORS[order]
        values[order - 1] = (np.einsum("nj,nkj->nk", basis, coefficients[:, :, order:])
                             / durations[:, None] ** order)
    return values


@functools.lru_cache(maxsize=8)
def _grid_basis(intervals: int) -> FloatArray:
    """(4, intervals + 1, 8): the 1st to 4th τ-derivatives of the monomials at 0…1."""
    tau = np.linspace(0.0, 1.0, intervals + 1)
    basis = np.zeros((4, tau.size, COEFFICIENT_COUNT))
    for order in range(1, 5):
        powers = np.arange(COEFFICIENT_COUNT - order)
        basis[order - 1, :, order:] = tau[:, None] ** powers * _DERIVATIVE_FACTORS[order]
    basis.setflags(write=False)
    return basis


def _grid_derivatives(coefficients: FloatArray, durations: FloatArray,
                      intervals: int) -> FloatArray:
    """(4, M × (intervals + 1), 4): the 1st to 4th time derivatives at every segment's
    samples (segment-major)."""
    basis = _grid_basis(intervals)
    values = np.einsum("osj,mkj->omsk", basis, coefficients)
    values /= durations[None, :, None, None] ** np.arange(1, 5)[:, None, None, None]
    return np.asarray(values.reshape(4, -1, AXIS_COUNT), dtype=np.float64)


def _quantities(derivatives: FloatArray, limits: _Limits) -> FloatArray:
    """(3, 4, n): each limited quantity's F and its 1st and 2nd time derivatives."""
    velocity, acceleration, jerk, snap = derivatives
    v, a, j, s = velocity[:, :YAW], acceleration[:, :YAW], jerk[:, :YAW], snap[:, :YAW]

    def dot(left: FloatArray, right: FloatArray) -> FloatArray:
        return np.asarray(np.einsum("nk,nk->n", left, right), dtype=np.float64)

    # |a_h| − tan θ a_z; where the horizontal acceleration vanishes it is at a minimum, and the
    # derivatives are taken as 0 there.
    horizontal = np.hypot(a[:, 0], a[:, 1])
    safe = np.where(horizontal > 0.0, horizontal, 1.0)
    along = dot(a[:, :2], j[:, :2]) / safe
    lean_rate = along - limits.tan_tilt * j[:, 2]
    lean_curvature = ((dot(j[:, :2], j[:, :2]) + dot(a[:, :2], s[:, :2])) / safe
                      - along**2 / safe - limits.tan_tilt * s[:, 2])
    lean_rate = np.where(horizontal > 0.0, lean_rate, 0.0)
    lean_curvature = np.where(horizontal > 0.0, lean_curvature, 0.0)
    yaw_rate, yaw_acceleration, yaw_jerk = velocity[:, YAW], acceleration[:, YAW], jerk[:, YAW]
    return np.array([
        [dot(v, v), dot(a, a), horizontal - limits.tan_tilt * a[:, 2], yaw_rate**2],
        [2.0 * dot(v, a), 2.0 * dot(a, j), lean_rate, 2.0 * yaw_rate * yaw_acceleration],
        [2.0 * (dot(a, a) + dot(v, j)), 2.0 * (dot(j, j) + dot(a, s)), lean_curvature,
         2.0 * (yaw_acceleration**2 + yaw_rate * yaw_jerk)],
    ])


def _exact_factors(coefficients: FloatArray, durations: FloatArray, limits: _Limits,
                   intervals: int) -> FloatArray:
    """(M, 4) per segment and limit, the scale factor of the segment's true peak: the samples'
    highest, each of their local maxima near it refined by Newton's method on the quantity's
    derivative (kept within the samples either side; a refinement can only raise a peak)."""
    segments = len(durations)
    tau = np.linspace(0.0, 1.0, intervals + 1)
    sampled = _quantities(_grid_derivatives(coefficients, durations, intervals),
                          limits)[0].reshape(QUANTITY_COUNT, segments, tau.size)
    peaks = sampled.max(axis=2)  # (quantity, segment)

    # Candidates: each segment's top sample, and its samples' other local maxima within 10 %
    # of its range of the top.
    padded = np.pad(sampled, ((0, 0), (0, 0), (1, 1)), constant_values=-np.inf)
    local = (sampled > padded[:, :, :-2]) & (sampled >= padded[:, :, 2:])
    spread = peaks - sampled.min(axis=2)
    local &= sampled >= (peaks - 0.1 * spread)[:, :, None]
    local[np.arange(QUANTITY_COUNT)[:, None], np.arange(segments)[None, :],
          sampled.argmax(axis=2)] = True
    quantity, segment_index, sample = np.nonzero(local)
    step = 1.0 / intervals
    low = np.maximum(tau[sample] - step, 0.0)
    high = np.minimum(tau[sample] + step, 1.0)
    position = tau[sample].copy()
    candidate_coefficients = coefficients[segment_index]
    time = durations[segment_index]
    which = np.arange(quantity.size)
    best = sampled[quantity, segment_index, sample]
    for _ in range(POLISH_STEPS):
        values = _quantities(_derivatives(candidate_coefficients, time, position), limits)
        value, slope, curvature = values[:, quantity, which]
        best = np.maximum(best, value)
        # A Newton step towards the maximum where the quantity is concave, else a step uphill.
        newton = np.where(curvature < 0.0,
                          -slope / np.where(curvature < 0.0, curvature, -1.0) / time,
                          np.sign(slope) * 0.5 * (high - low))
        position = np.clip(position + newton, low, high)
    values = _quantities(_derivatives(candidate_coefficients, time, position), limits)
    best = np.maximum(best, values[0, quantity, which])
    np.maximum.at(peaks, (quantity, segment_index), best)
    return _factors(peaks.T, limits)


def _check_intervals(durations: FloatArray, quantum: float) -> int:
    """Intervals per segment for the final check and the clearance test: at most quantum/2
    apart (up to 4096 per segment), CHECK_SAMPLES at least (the same count for every segment,
    so the samples form one array)."""
    return min(max(CHECK_SAMPLES, math.ceil(2.0 * float(durations.max()) / quantum)), 4096)


def _reshaped(system: _System, shape: FloatArray, limits: _Limits) -> FloatArray:
    """Segment times as short as the limits allow on the iteration samples, from the given
    proportions (a heuristic).

    The minimum-snap shape (in τ) depends only on the times' proportions, so for given
    proportions the shortest times that meet the limits (on the samples) are one uniform
    scaling, found exactly without solving again.  The proportions are then reshaped: each
    segment's time is multiplied by (its own scale factor / the binding one) ** e, which
    shortens the segments that are below their limits (e > 0), or, where the segments are so
    coupled that this lengthens the total, by the inverse (e < 0), which lengthens them and
    can calm the binding ones; a reshaping is kept only if it shortens the total, else e is
    halved.  Done when every segment is within 3 % of binding, or after 30 passes."""
    coefficients = system.solve(shape)
    factors = _sampled_factors(coefficients, shape, limits)
    scale = float(factors.max())
    times = shape * scale
    ratios = factors / scale
    exponent = FIRST_STEP
    for _ in range(ALLOCATION_ITERATIONS):
        if np.all(ratios >= BINDING) or exponent < SMALLEST_STEP:
            break
        for sign in (1.0, -1.0):
            # a segment that asks nothing of any limit (a ratio of 0) is not stretched to ∞
            trial = times * np.maximum(ratios, SMALLEST_RATIO) ** (sign * exponent)
            trial_coefficients = system.solve(trial)
            trial_factors = _sampled_factors(trial_coefficients, trial, limits)
            trial_scale = float(trial_factors.max())
            if trial_scale * trial.sum() < (1.0 - IMPROVEMENT) * times.sum():
                times = trial * trial_scale
                ratios = trial_factors / trial_scale
                break
        else:
            exponent *= 0.5
    return times


def _whole_quanta(times: FloatArray, quantum: float) -> FloatArray:
    """How many quanta each of ``times`` takes, rounded up (one at least)."""
    return np.asarray(np.maximum(np.ceil(times / quantum - 1e-9), 1.0), dtype=np.float64)


def _lengthened(system: _System, times: FloatArray, limits: _Limits,
                quantum: float) -> tuple[FloatArray, FloatArray] | None:
    """``times`` in whole quanta, each segment lengthened where its exact peaks still break a
    limit, and the coefficients they give; None if that does not settle."""
    multiples = _whole_quanta(times, quantum)
    for attempt in range(LENGTHEN_ROUNDS):
        times = multiples * quantum
        coefficients = system.solve(times)
        factors = _exact_factors(coefficients, times, limits, CHECK_SAMPLES).max(axis=1)
        over = factors > 1.0
        if not over.any():
            return times, coefficients
        if attempt < LENGTHEN_ROUNDS // 2:
            # by at most LENGTHEN_STEP a round: lengthening some segments alone can make their
            # neighbours' peaks, and then their own, grow without end
            step = np.minimum(factors, LENGTHEN_STEP)
            needed = np.maximum(np.ceil(multiples * step - 1e-9), multiples + 1.0)
            multiples = np.where(over, needed, multiples)
        else:  # the local fix does not settle: all of them, by the worst factor
            multiples = np.maximum(np.ceil(multiples * float(factors.max()) - 1e-9),
                                   multiples + 1.0)
    return None


def _scaled_whole(system: _System, times: FloatArray, limits: _Limits,
                  quantum: float) -> tuple[FloatArray, FloatArray] | None:
    """``times`` in whole quanta, scaled as a whole where the exact peaks still break a limit
    (which keeps the curve, as lengthening single segments does not), and the coefficients they
    give; None if that does not settle."""
    for _ in range(UNIFORM_ROUNDS):
        rounded = _whole_quanta(times, quantum) * quantum
        coefficients = system.solve(rounded)
        worst = float(_exact_factors(coefficients, rounded, limits, CHECK_SAMPLES).max())
        if worst <= 1.0:
            return rounded, coefficients
        times = times * max(worst, 1.0 + 1e-3)
    return None


def _refined(system: _System, times: FloatArray, limits: _Limits,
             corridor: tuple[FloatArray, float] | None) -> FloatArray:
    """Times no longer in all than ``times`` (which meet the limits on the iteration samples)
    that meet them too: the least total time with every segment's scale factor at most 1, by
    SLSQP (scipy) over the logarithms of the times, from these, with finite-difference
    gradients of the factors.  The factors are maxima over samples, so only piecewise smooth:
    the result is scaled to meet the limits exactly and kept only if it is shorter.  With a
    ``corridor`` (the route and its width), every segment's iteration samples are kept within
    it too (the scaling does not change the curve)."""
    start = np.log(times)

    def margins(log_times: FloatArray) -> FloatArray:
        durations = np.exp(log_times)
        try:
            coefficients = system.solve(durations)
        except ArithmeticError:  # a trial too lopsided to solve breaks every limit
            return np.full(times.size * (1 if corridor is None else 2), -1.0)
        margin = 1.0 - _sampled_factors(coefficients, durations, limits)
        if corridor is not None:
            route, width = corridor
            samples = _segment_samples(coefficients, durations, ITERATION_SAMPLES)
            away = _chord_distances(route, samples).max(axis=1)
            margin = np.concatenate([margin, 1.0 - away / (CORRIDOR_SHARE * width)])
        return np.where(np.isfinite(margin), margin, -1.0)

    import scipy.optimize  # here, not at import (see _Group.solve)

    with np.errstate(all="ignore"):
        result = scipy.optimize.minimize(
            lambda log_times: float(np.exp(log_times).sum()), start,
            jac=lambda log_times: np.exp(log_times), method="SLSQP",
            bounds=list(zip(start - REFINE_RANGE, start + REFINE_RANGE, strict=True)),
            constraints=[{"type": "ineq", "fun": margins}],
            options={"maxiter": REFINE_ITERATIONS, "ftol": 1e-6})
        candidate = np.exp(np.asarray(result.x, dtype=np.float64))
        try:
            worst = float(_sampled_factors(system.solve(candidate), candidate, limits).max())
        except ArithmeticError:
            return times
    if not math.isfinite(worst) or worst <= 0.0 or worst * candidate.sum() >= times.sum():
        return times
    return np.asarray(candidate * worst, dtype=np.float64)


def _segment_samples(coefficients: FloatArray, durations: FloatArray,
                     intervals: int) -> FloatArray:
    """(M, intervals + 1, 4): every segment's values at evenly spaced times from its start to
    its end."""
    segments = len(durations)
    tau = np.linspace(0.0, 1.0, intervals + 1)
    segment = np.repeat(np.arange(segments), tau.size)
    samples = _evaluate_segments(coefficients, durations, segment, np.tile(tau, segments), 0)
    return samples.reshape(segments, tau.size, AXIS_COUNT)


def _chord_distances(route: FloatArray, samples: FloatArray) -> FloatArray:
    """(M, n): how far each sample of each segment is from the segment's straight chord, m."""
    start = route[:-1, None, :YAW]
    chord = (route[1:, :YAW] - route[:-1, :YAW])[:, None, :]
    length_squared = np.einsum("mik,mik->mi", chord, chord)
    along = np.einsum("mnk,mik->mn", samples[:, :, :YAW] - start, chord)
    share = np.clip(along / np.where(length_squared > 0.0, length_squared, 1.0), 0.0, 1.0)
    away = samples[:, :, :YAW] - start - share[:, :, None] * chord
    return np.asarray(np.sqrt(np.einsum("mnk,mnk->mn", away, away)), dtype=np.float64)


def _failing(route: FloatArray, coefficients: FloatArray, durations: FloatArray,
             quantum: float, clear: ClearanceTest | None, corridor: float | None) -> BoolArray:
    """(M,) per segment, whether some of its samples fail the clearance test or are farther
    than ``corridor`` from the segment's chord."""
    samples = _segment_samples(coefficients, durations, _check_intervals(durations, quantum))
    failing = np.zeros(len(durations), dtype=bool)
    if corridor is not None:
        failing |= (_chord_distances(route, samples) > corridor).any(axis=1)
    if clear is not None:
        flat = np.ascontiguousarray(samples[:, :, :YAW].reshape(-1, YAW))
        passed = np.asarray(clear(flat))
        if passed.shape != (flat.shape[0],):
            raise ValueError(f"clear() must return one bool per sample, shape "
                             f"({flat.shape[0]},), not {passed.shape}")
        failing |= ~passed.astype(bool).reshape(samples.shape[:2]).all(axis=1)
    return failing


def _with_midpoints(route: FloatArray, durations: FloatArray,
                    failing: BoolArray) -> tuple[FloatArray, FloatArray]:
    """The route with the midpoint of each failing segment's chord inserted (yaw free), and the
    times to start from: a split segment's time halved."""
    points = [route[0]]
    times: list[float] = []
    for i, split in enumerate(failing):
        if split:
            midpoint = np.empty(AXIS_COUNT)
            midpoint[:YAW] = 0.5 * (route[i, :YAW] + route[i + 1, :YAW])
            midpoint[YAW] = np.nan
            points.append(midpoint)
            times += [0.5 * float(durations[i])] * 2
        else:
            times.append(float(durations[i]))
        points.append(route[i + 1])
    return np.array(points), np.array(times)


def _split_long(route: FloatArray, longest: float) -> FloatArray:
    """The route with every chord longer than ``longest`` (m) split into equal parts by points
    on it (yaw free); ``longest`` is first raised where needed so that the splits add at most
    SPLIT_SEGMENTS segments in all (a slow cruise's short ``longest`` would otherwise make
    hundreds, and the time optimisation's cost grows with their number)."""
    chords = np.linalg.norm(np.diff(route[:, :YAW], axis=0), axis=1)
    longest = max(longest, float(chords.sum()) / SPLIT_SEGMENTS)
    points = [route[0]]
    for start, end in itertools.pairwise(route):
        parts = math.ceil(float(np.linalg.norm(end[:YAW] - start[:YAW])) / longest - 1e-9)
        for part in range(1, parts):
            point = start + (end - start) * (part / parts)
            point[YAW] = np.nan
            points.append(point)
        points.append(end)
    return np.array(points)


def thinned(points: npt.ArrayLike, tolerance: float) -> FloatArray:
    """``points`` (N+1, 4) without the free-yaw points (NaN yaw: a detour's corners) that the
    line through the others passes within ``tolerance`` (m, horizontally) of: each run of them
    between two given points thinned by Douglas–Peucker (shapely's ``simplify``), which keeps a
    subset of them.  The given points all stay."""
    route = _checked_route(points)
    given = np.nonzero(~np.isnan(route[:, YAW]))[0]
    kept = [0]
    for first, last in itertools.pairwise(given):
        if last - first > 1:
            line = shapely.LineString(route[first : last + 1, :2])
            simple = shapely.get_coordinates(shapely.simplify(line, tolerance,
                                                              preserve_topology=False))
            # the kept corners, in order, found among the run's own
            index = first
            for x, y in simple[1:-1]:
                index += 1
                while not (route[index, 0] == x and route[index, 1] == y):
                    index += 1
                kept.append(int(index))
        kept.append(int(last))
    return route[kept]


def plan(points: npt.ArrayLike, *, speed: float, acceleration: float, max_tilt: float,
         gravity: float, quantum: float, clear: ClearanceTest | None = None,
         max_inserted: int = 64, yaw_rate: float = 1.0,
         corridor: float | None = None, refine: bool = True,
         longest: float | None = None) -> Trajectory | None:
    """The minimum-snap trajectory through points (N+1, 4) (x, y, altitude, yaw; yaw NaN =
    free, as in solve), starting and ending at rest, whose segment times are whole multiples of
    quantum (s) and are as short as the limits allow:

      - speed: |velocity| (3-D) never above it, m/s;
      - acceleration: |acceleration| (3-D, of x/y/altitude) never above it, m/s²;
      - max_tilt: the tilt the acceleration asks for, atan2(|horizontal accel|, gravity +
        vertical accel (altitude up)), never above it, rad (0 < max_tilt < π/2);
      - yaw_rate: |yaw rate| never above it, rad/s.

    The final check takes each segment's true peaks (the samples' local maxima refined by
    Newton's method), not only the samples.  Consecutive points at the same place with the same
    yaw (or a free one) are merged first; a change of yaw at one place is a turn in place.

    clear(samples) takes (n, 3) [x, y, altitude] samples (every segment at CHECK_SAMPLES or
    more intervals, at most quantum/2 apart) and returns a bool (n,) array, True where the
    sample keeps the clearance.  While some sample fails, the midpoint of the straight chord of
    each segment with a failing sample is inserted (yaw free), and the times are allocated and
    the trajectory solved again (Richter et al.: the caller guarantees that the straight
    polyline through the given points keeps the clearance).  With a ``corridor`` (m) a segment
    that strays farther than that from its straight chord is split the same way, which keeps
    the curve from swinging wide of a sharp corner.  The times of the route that passes are
    then shortened by an optimiser (SLSQP, unless not ``refine``: quicker to plan, and longer to
    fly) where the trajectory still passes.  With ``longest`` (m), every chord longer than that
    is first split into equal parts (points with yaw free, not counted as inserted; longer
    parts where that would make more than SPLIT_SEGMENTS segments): a segment
    that must speed up, cruise and slow down is a poor fit for one polynomial, and the split
    gives the times more to shape.  None if that would take more than max_inserted points in
    all, or if the limits cannot be met.  ValueError on bad input."""
    route = _checked_route(points)
    limits = _Limits(
        speed=_positive("speed", speed),
        acceleration=_positive("acceleration", acceleration),
        max_tilt=_positive("max_tilt", max_tilt),
        tan_tilt=math.tan(max_tilt),
        gravity=_positive("gravity", gravity),
        yaw_rate=_positive("yaw_rate", yaw_rate),
    )
    if not max_tilt < 0.5 * math.pi:
        raise ValueError(f"max_tilt must be below π/2 rad, not {max_tilt!r}")
    quantum = _positive("quantum", quantum)
    if corridor is not None:
        corridor = _positive("corridor", corridor)
    if isinstance(max_inserted, bool) or not isinstance(max_inserted, int) or max_inserted < 0:
        raise ValueError(f"max_inserted must be a whole number >= 0, not {max_inserted!r}")
    route = _merged(route)
    if route.shape[0] < 2:
        raise ValueError("points must hold two different points at least (these are all at "
                         "one place with one yaw)")
    if longest is not None:
        route = _split_long(route, _positive("longest", longest))

    shape = _initial_durations(route, limits)
    inserted = 0
    while True:
        system = _System(route)
        allocated = _lengthened(system, _reshaped(system, shape, limits), limits, quantum)
        if allocated is None:
            return None
        durations, coefficients = allocated
        failing = _failing(route, coefficients, durations, quantum, clear, corridor)
        if not failing.any():
            break
        inserted += int(failing.sum())
        if inserted > max_inserted:
            return None
        route, shape = _with_midpoints(route, durations, failing)

    if refine:
        # The reshaping is a heuristic: the times it found, shortened by an optimiser and
        # rounded either way, are kept where the trajectory they give still passes the tests.
        refined = _refined(system, durations, limits,
                           None if corridor is None else (route, corridor))
        for candidate in (_scaled_whole(system, refined, limits, quantum),
                          _lengthened(system, refined, limits, quantum)):
            if (candidate is not None and candidate[0].sum() < durations.sum() - 0.5 * quantum
                    and not _failing(route, candidate[1], candidate[0], quantum, clear,
                                     corridor).any()):
                durations, coefficients = candidate

    solved = route.copy()
    solved[:-1, YAW] = coefficients[:, YAW, 0]
    return Trajectory(points=solved, durations=durations, coefficients=coefficients)
