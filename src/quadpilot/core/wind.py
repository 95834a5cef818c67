"""The air the vehicle meets, inside compiled code: mean wind with shear, Dryden turbulence, gusts.

Everything reads the ``WIND .. GUSTS`` entries of the parameter vector
(:mod:`quadpilot.core.params`) and works on plain floats and a small per-vehicle array ``air``
(:data:`AIR_SIZE` float64 values, all zeros for a flight that has drawn no sample yet); no
temporaries are created per call.

**Random numbers.**  A counter-based generator: the ``i``-th uniform of a stream is the SplitMix64
finaliser of ``K + i·γ`` (γ the golden-ratio increment), with ``K`` the finaliser of the 64-bit key
(the ``SEED_HIGH``/``SEED_LOW`` halves).  Step ``k`` (the ``k``-th sample of a flight) uses the
uniforms ``192k .. 192k+191``, three blocks from which the polar form of Box–Muller takes the five
Gaussian numbers it needs (:func:`gaussian_pair`).  A sample
therefore depends only on (seed, step, axis) — and on the path flown, which sets the filters'
coefficients — never on how a flight is cut into blocks, on threads or on the batch size.

**Mean wind** (MIL-F-8785C): uniform, or the log law ``W(h) = W_ref·ln(h/z0)/ln(h_ref/z0)`` for
``h > z0`` and 0 below, ``h`` the altitude above the ground (altitude 0).

**Dryden turbulence** (MIL-F-8785C, low altitude).  Mode 1: from W20, with the altitude clamped to
10..1000 ft, ``σ_w = 0.1·W20``, ``σ_u = σ_v = σ_w/(0.177 + 0.000823 h)^0.4``, ``L_w = h``,
``L_u = L_v = h/(0.177 + 0.000823 h)^1.2`` (h in feet, L converted to metres).  Mode 2: σ and L as
given.  Axes: u along the mean wind's horizontal direction (north when there is none), v across it
to the right (horizontal), w down.  The frozen-field speed is
``V = max(|v_vehicle − W_mean(h)|, FROZEN_SPEED_FLOOR)``.

Discretisation: each filter is written in time scaled by its own ``T = L/V``, where it is one fixed
process with a fixed stationary covariance ``P0``; a step of ``dt`` advances it by
``Δ = dt·V/L`` with the *exact* discretisation ``x ← Φ(Δ)x + w``, ``Cov w = P0 − Φ P0 Φᵀ``
(exact covariance discretisation, not Tustin).  So the state's covariance is ``P0`` after every
step whatever ``V`` and ``h`` do from step to step — the form is stable under varying
coefficients — and the output is ``σ(h)·c·x``.

- u, ``H_u = σ_u√(2L_u/πV)/(1 + T s)``: the unit AR(1) ``ξ ← a ξ + √(1 − a²) ε``, ``a = e^(−Δ)``.
- v and w, ``H = σ√(L/πV)(1 + √3 T s)/(1 + T s)²``: states ``x1 = n/(1+s)``, ``x2 = x1/(1+s)``
  (s in scaled time), output ``σ(√3 x1 + (1 − √3) x2)``, ``P0 = [[1/2, 1/4], [1/4, 1/4]]``,
  ``Φ = e^(−Δ)[[1, 0], [Δ, 1]]`` and ``Cov w = [[P1/2, P2/4], [P2/4, P3/4]]`` with
  ``Pn = P(n, 2Δ)`` the regularised incomplete gamma function (a series for small Δ, so no
  precision is lost at 1 ms steps through a 300 m scale length).

At the first sample the states are drawn from ``P0`` itself: a flight begins in developed
turbulence, not in a calm second.

**Gusts**: each row of the table adds ``velocity·½(1 − cos(2π(t − start)/T))`` for
``start ≤ t ≤ start + T``, at ``t = (samples drawn so far)·dt``.

With ``NUMBA_DISABLE_JIT=1`` the same code runs as Python on numpy scalars and gives the same
numbers bit for bit; numpy then warns of the 64-bit wrap-around that SplitMix64 relies on.
"""

import math

import numpy as np

from quadpilot.core import params as P
from quadpilot.core._jit import jit

# The per-vehicle turbulence memory carried between blocks (all zeros = nothing drawn yet)
AIR_COUNTER = 0  # samples drawn so far (an exact integer in a float64)
AIR_U = 1  # ξ, the unit u filter state
AIR_V = 2  # x1, x2 of the v filter
AIR_W = 4  # x1, x2 of the w filter
AIR_SIZE = 6

POLAR_ATTEMPTS = 32  # uniform pairs set aside for one Gaussian pair (polar method)
UNIFORMS_PER_PAIR = 2 * POLAR_ATTEMPTS
UNIFORMS_PER_STEP = 3 * UNIFORMS_PER_PAIR  # three pairs: five Gaussian numbers used, one spare

FOOT = 0.3048  # m
KNOT = 1852.0 / 3600.0  # m/s
LOW_ALTITUDE_MIN_FT = 10.0  # the low-altitude model's range, MIL-F-8785C
LOW_ALTITUDE_MAX_FT = 1000.0

_GAMMA = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S32 = np.uint64(32)
_S11 = np.uint64(11)
_ONE = np.uint64(1)
_PER_STEP = np.uint64(UNIFORMS_PER_STEP)
_PER_PAIR = np.uint64(UNIFORMS_PER_PAIR)
_UNIT = 2.0**-53
_TWO_PI = 2.0 * math.pi
_SQRT3 = math.sqrt(3.0)
_SQRT2 = math.sqrt(2.0)
_HALF_SQRT2 = 0.5 * _SQRT2  # Cholesky factor of P0: [[1/√2, 0], [√2/4, 1/√8]]
_QUARTER_SQRT2 = 0.25 * _SQRT2
_SQRT_EIGHTH = math.sqrt(0.125)
_SERIES_LIMIT = 1.0  # below this x, P(n, x) by its series


@jit
def _mix(z: np.uint64) -> np.uint64:
    """The SplitMix64 finaliser (a bijection of 64-bit words)."""
    z = (z ^ (z >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    return z ^ (z >> _S31)


# Helpers called inside air_velocity take plain numbers, not arrays: a call that passes an array
# costs reference counting, which is most of the time of a still-air step.

@jit
def _key(high: float, low: float) -> np.uint64:
    seed = (np.uint64(high) << _S32) | np.uint64(low)
    return _mix(seed + _GAMMA)


@jit
def stream_key(params: np.ndarray) -> np.uint64:
    """The stream's key K: the finaliser of the 64-bit seed held as two exact 32-bit halves."""
    return _key(params[P.SEED_HIGH], params[P.SEED_LOW])


@jit
def uniform(key: np.uint64, index: np.uint64) -> float:
    """The ``index``-th uniform number of the stream ``key``, in (0, 1) (53 bits, never 0)."""
    word = _mix(key + index * _GAMMA)
    return (float(word >> _S11) + 0.5) * _UNIT


@jit
def gaussian_pair(key: np.uint64, index: np.uint64) -> tuple[float, float]:
    """Two independent standard normal numbers from the uniforms ``index ..`` of the stream.

    Marsaglia's polar form of Box–Muller: a point of the square ``(2·U − 1)²`` taken from the
    uniforms ``index + 2j``, ``index + 2j + 1`` for the first attempt ``j`` that falls inside the
    unit disc (π/4 of them do), scaled by ``√(−2 ln s / s)``.  Attempts are counted, not drawn from
    a moving state, so the result is still a function of (key, index); after
    :data:`POLAR_ATTEMPTS` misses (probability 4e-22) the trigonometric Box–Muller of the first
    attempt is used.
    """
    # (a loop with its exit condition up front: written as a for loop with a return inside, it
    # compiled to code five times slower)
    a = 2.0 * uniform(key, index) - 1.0
    b = 2.0 * uniform(key, index + _ONE) - 1.0
    square = a * a + b * b
    attempt = 1
    while not square < 1.0 and attempt < POLAR_ATTEMPTS:
        first = index + np.uint64(2 * attempt)
        a = 2.0 * uniform(key, first) - 1.0
        b = 2.0 * uniform(key, first + _ONE) - 1.0
        square = a * a + b * b
        attempt += 1
    if square < 1.0:  # never 0: the uniforms are odd multiples of 2^-53 away from 1/2
        factor = math.sqrt(-2.0 * math.log(square) / square)
        return a * factor, b * factor
    radius = math.sqrt(-2.0 * math.log(uniform(key, index)))
    angle = _TWO_PI * uniform(key, index + _ONE)
    return radius * math.cos(angle), radius * math.sin(angle)


@jit
def step_gaussians(key: np.uint64, step: float) -> tuple[float, float, float, float, float]:
    """The five standard normal numbers of sample ``step``: u, then v's two, then w's two."""
    base = np.uint64(step) * _PER_STEP
    n0, n1 = gaussian_pair(key, base)
    n2, n3 = gaussian_pair(key, base + _PER_PAIR)
    n4, _ = gaussian_pair(key, base + _PER_PAIR + _PER_PAIR)
    return n0, n1, n2, n3, n4


@jit
def _shear_factor(shear: float, reference_height: float, roughness: float, altitude: float
                  ) -> float:
    """W(h)/W(h_ref): 1 without shear, else ln(h/z0)/ln(h_ref/z0) above z0 and 0 below."""
    if shear == 0.0:
        return 1.0
    if not altitude > roughness:
        return 0.0
    return math.log(altitude / roughness) / math.log(reference_height / roughness)


@jit
def mean_wind(params: np.ndarray, altitude: float) -> tuple[float, float, float]:
    """The mean wind (NED, m/s, where the air moves to) at ``altitude`` (m above the ground)."""
    factor = _shear_factor(params[P.WIND_SHEAR], params[P.WIND_REFERENCE_HEIGHT],
                           params[P.WIND_ROUGHNESS], altitude)
    if factor == 1.0:
        return params[P.WIND_NORTH], params[P.WIND_EAST], params[P.WIND_DOWN]
    return params[P.WIND_NORTH] * factor, params[P.WIND_EAST] * factor, params[P.WIND_DOWN] * factor


@jit
def low_altitude_model(w20: float, altitude: float
                       ) -> tuple[float, float, float, float, float, float]:
    """MIL-F-8785C low-altitude (σ_u, σ_v, σ_w) in m/s and (L_u, L_v, L_w) in m, from W20 (m/s)
    and the altitude (m), clamped to 10..1000 ft."""
    height = min(max(altitude, LOW_ALTITUDE_MIN_FT * FOOT), LOW_ALTITUDE_MAX_FT * FOOT)
    factor = (0.177 + 0.000823 * (height / FOOT)) ** 0.4
    sigma_w = 0.1 * w20
    sigma_uv = sigma_w / factor
    scale_uv = height / (factor * factor * factor)
    return sigma_uv, sigma_uv, sigma_w, scale_uv, scale_uv, height


@jit
def turbulence_model(params: np.ndarray, altitude: float
                     ) -> tuple[float, float, float, float, float, float]:
    """(σ_u, σ_v, σ_w) in m/s and (L_u, L_v, L_w) in m at ``altitude``, for the params' mode."""
    if params[P.TURBULENCE] == 1.0:
        return low_altitude_model(params[P.TURBULENCE_W20], altitude)
    return (params[P.TURBULENCE_SIGMA_U], params[P.TURBULENCE_SIGMA_V],
            params[P.TURBULENCE_SIGMA_W], params[P.TURBULENCE_SCALE_U],
            params[P.TURBULENCE_SCALE_V], params[P.TURBULENCE_SCALE_W])


@jit
def _axes(north: float, east: float) -> tuple[float, float]:
    """cos and sin of the u axis's heading: along (north, east), or north when that is zero."""
    horizontal = math.sqrt(north * north + east * east)
    if horizontal > 0.0:
        return north / horizontal, east / horizontal
    return 1.0, 0.0


@jit
def incomplete_gamma_123(x: float, decay: float) -> tuple[float, float, float]:
    """(P(1, x), P(2, x), P(3, x)), the regularised lower incomplete gamma functions
    ``P(n, x) = 1 − e^(−x)·Σ_{k<n} x^k/k!``, each to full relative precision for x ≥ 0, given
    ``decay = e^(−x)``."""
    if x >= _SERIES_LIMIT:
        return 1.0 - decay, 1.0 - decay * (1.0 + x), 1.0 - decay * (1.0 + x + 0.5 * x * x)
    # P(n, x) = e^(−x)·Σ_{k≥n} x^k/k!: the tail from k = 3 first, to its last significant term
    term = x * x * x / 6.0
    tail = term
    for k in range(4, 40):
        term *= x / k
        tail += term
        if term <= 1e-17 * tail:
            break
    square = 0.5 * x * x
    return decay * (x + square + tail), decay * (square + tail), decay * tail


@jit
def _advance_second_order(x1: float, x2: float, delta: float, noise1: float, noise2: float
                          ) -> tuple[float, float, float, float]:
    """One exact step of Δ (scaled time) of the v/w filter states (x1, x2): the new states, and
    e^(−Δ) and √P(1, 2Δ), which the u filter shares when its Δ is the same."""
    e = math.exp(-delta)
    p1, p2, p3 = incomplete_gamma_123(2.0 * delta, e * e)
    l11 = math.sqrt(0.5 * p1)
    l21 = 0.25 * p2 / l11 if l11 > 0.0 else 0.0
    # l22² = P3/4 − l21² = (2·P1·P3 − P2²)/(8·P1)
    l22 = math.sqrt(max(2.0 * p1 * p3 - p2 * p2, 0.0) / (8.0 * p1)) if p1 > 0.0 else 0.0
    return (e * x1 + l11 * noise1, e * (delta * x1 + x2) + l21 * noise1 + l22 * noise2, e,
            _SQRT2 * l11)


@jit
def air_velocity(params: np.ndarray, air: np.ndarray, altitude: float, v_north: float,
                 v_east: float, v_down: float, dt: float) -> tuple[float, float, float]:
    """The NED air velocity (m/s) at the vehicle for the next step: the mean wind at ``altitude``
    plus turbulence plus gusts at ``t = air[AIR_COUNTER]·dt``; advances the turbulence one step.

    ``(v_north, v_east, v_down)`` is the vehicle's NED velocity (m/s), which sets the frozen-field
    speed; ``dt`` the step (s).
    """
    step = air[AIR_COUNTER]
    air[AIR_COUNTER] = step + 1.0
    if params[P.WIND] == 0.0:
        return 0.0, 0.0, 0.0
    reference_north = params[P.WIND_NORTH]
    reference_east = params[P.WIND_EAST]
    factor = _shear_factor(params[P.WIND_SHEAR], params[P.WIND_REFERENCE_HEIGHT],
                           params[P.WIND_ROUGHNESS], altitude)
    north = reference_north * factor
    east = reference_east * factor
    down = params[P.WIND_DOWN] * factor
    mode = params[P.TURBULENCE]
    if mode != 0.0:
        if mode == 1.0:
            sigma_u, sigma_v, sigma_w, scale_u, scale_v, scale_w = low_altitude_model(
                params[P.TURBULENCE_W20], altitude)
        else:
            sigma_u = params[P.TURBULENCE_SIGMA_U]
            sigma_v = params[P.TURBULENCE_SIGMA_V]
            sigma_w = params[P.TURBULENCE_SIGMA_W]
            scale_u = params[P.TURBULENCE_SCALE_U]
            scale_v = params[P.TURBULENCE_SCALE_V]
            scale_w = params[P.TURBULENCE_SCALE_W]
        key = _key(params[P.SEED_HIGH], params[P.SEED_LOW])
        n0, n1, n2, n3, n4 = step_gaussians(key, step)
        if step == 0.0:  # the stationary distribution, P0 = [[1/2, 1/4], [1/4, 1/4]] for v, w
            air[AIR_U] = n0
            air[AIR_V] = _HALF_SQRT2 * n1
            air[AIR_V + 1] = _QUARTER_SQRT2 * n1 + _SQRT_EIGHTH * n2
            air[AIR_W] = _HALF_SQRT2 * n3
            air[AIR_W + 1] = _QUARTER_SQRT2 * n3 + _SQRT_EIGHTH * n4
        else:
            relative = math.sqrt((v_north - north) ** 2 + (v_east - east) ** 2
                                 + (v_down - down) ** 2)
            speed = max(relative, params[P.FROZEN_SPEED_FLOOR])
            delta_u = dt * speed / scale_u
            air[AIR_V], air[AIR_V + 1], decay_v, spread_v = _advance_second_order(
                air[AIR_V], air[AIR_V + 1], dt * speed / scale_v, n1, n2)
            air[AIR_W], air[AIR_W + 1], _, _ = _advance_second_order(
                air[AIR_W], air[AIR_W + 1], dt * speed / scale_w, n3, n4)
            # a = e^(−Δ) and √(1 − a²) = √P(1, 2Δ): v's own when L_u = L_v (mode 1)
            if scale_u == scale_v:
                decay_u = decay_v
                spread_u = spread_v
            else:
                decay_u = math.exp(-delta_u)
                spread_u = math.sqrt(-math.expm1(-2.0 * delta_u))
            air[AIR_U] = decay_u * air[AIR_U] + spread_u * n0
        u = sigma_u * air[AIR_U]
        v = sigma_v * (_SQRT3 * air[AIR_V] + (1.0 - _SQRT3) * air[AIR_V + 1])
        w = sigma_w * (_SQRT3 * air[AIR_W] + (1.0 - _SQRT3) * air[AIR_W + 1])
        cos_axis, sin_axis = _axes(reference_north, reference_east)
        north += cos_axis * u - sin_axis * v
        east += sin_axis * u + cos_axis * v
        down += w
    count = int(params[P.GUST_COUNT])
    if count > 0:
        time = step * dt
        for row in range(count):
            base = P.GUSTS + P.GUST_SIZE * row
            start = params[base]
            duration = params[base + 1]
            if start <= time <= start + duration:
                shape = 0.5 * (1.0 - math.cos(_TWO_PI * (time - start) / duration))
                north += params[base + 2] * shape
                east += params[base + 3] * shape
                down += params[base + 4] * shape
    return north, east, down


@jit
def air_velocity_series(params: np.ndarray, air: np.ndarray, altitude: np.ndarray,
                        velocity: np.ndarray, dt: float, out: np.ndarray) -> None:
    """``out[k] = air_velocity(params, air, altitude[k], *velocity[k], dt)`` for every row of
    ``out``: the air a vehicle meets along a given path, continuing from ``air``."""
    for k in range(out.shape[0]):
        north, east, down = air_velocity(params, air, altitude[k], velocity[k, 0],
                                         velocity[k, 1], velocity[k, 2], dt)
        out[k, 0] = north
        out[k, 1] = east
        out[k, 2] = down
