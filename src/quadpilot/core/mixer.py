"""Plus-configuration rotor mixing (paper eqs. 11–13, corrected) and its inverse.

Rotor 1 is at the front (+x body), 2 on the right (+y), 3 at the back, 4 on the left; 1 and 3 spin
one way, 2 and 4 the other.  With ``s_i = Ω_i²``:

    u1 = b (s1 + s2 + s3 + s4)          total thrust, N, along −z body
    u2 = b l (s4 − s2)                   roll torque, N·m   (right rotor faster → roll left)
    u3 = b l (s1 − s3)                   pitch torque, N·m  (front rotor faster → nose up)
    u4 = d (−s1 + s2 − s3 + s4)          yaw torque, N·m

This module is the only place that writes either direction down, and the only place that
saturates: :func:`saturating_rotor_speeds` is what the controller uses.
"""

import math

import numpy as np

from quadpilot.core._jit import jit


@jit
def inputs_from_squared_speeds(
    s1: float, s2: float, s3: float, s4: float, thrust: float, arm: float, drag: float
) -> tuple[float, float, float, float]:
    """(u1, u2, u3, u4) from squared rotor speeds, thrust and drag coefficients and arm length."""
    u1 = thrust * (s1 + s2 + s3 + s4)
    u2 = thrust * arm * (s4 - s2)
    u3 = thrust * arm * (s1 - s3)
    u4 = drag * (-s1 + s2 - s3 + s4)
    return u1, u2, u3, u4


@jit
def squared_speeds_from_inputs(
    u1: float, u2: float, u3: float, u4: float, thrust: float, arm: float, drag: float
) -> tuple[float, float, float, float]:
    """Squared rotor speeds (Ω1², Ω2², Ω3², Ω4²) that produce (u1, u2, u3, u4) exactly.

    A result may be negative: the inputs then ask for more than the rotors can give, and the caller
    decides how to saturate.
    """
    collective, roll, pitch, yaw = _terms(u1, u2, u3, u4, thrust, arm, drag)
    return _squares(collective, roll, pitch, yaw)


@jit
def _terms(
    u1: float, u2: float, u3: float, u4: float, thrust: float, arm: float, drag: float
) -> tuple[float, float, float, float]:
    # The inverse splits into a collective part and one part per torque, in squared rotor speed.
    return u1 / (4.0 * thrust), u2 / (2.0 * thrust * arm), u3 / (2.0 * thrust * arm), u4 / (
        4.0 * drag
    )


@jit
def _squares(collective: float, roll: float, pitch: float, yaw: float
             ) -> tuple[float, float, float, float]:
    return collective + pitch - yaw, collective - roll + yaw, collective - pitch - yaw, (
        collective + roll + yaw
    )


@jit
def saturating_rotor_speeds(
    u1: float, u2: float, u3: float, u4: float, thrust: float, arm: float, drag: float,
    low: float, high: float, out: np.ndarray,
) -> bool:
    """Rotor speeds (rad/s) into ``out`` for the inputs u1..u4, saturated to [low, high] rad/s.

    When the rotors cannot give all four inputs, authority is kept in this order: roll and pitch
    torque first (scaled down together, keeping their ratio, only if they do not fit even with the
    thrust centred in the range), then total thrust (moved only as far as needed), and yaw torque
    last (cut to the headroom left).  Returns whether any input had to be given up.
    """
    collective, roll, pitch, yaw = _terms(u1, u2, u3, u4, thrust, arm, drag)
    low2 = low * low
    high2 = high * high
    saturated = False
    for square in _squares(collective, roll, pitch, yaw):
        if square < low2 or square > high2:
            saturated = True
    if saturated:
        spread = max(abs(roll), abs(pitch))
        half_range = 0.5 * (high2 - low2)
        if spread > half_range:
            scale = half_range / spread
            roll *= scale
            pitch *= scale
            spread = half_range
        collective = min(max(collective, low2 + spread), high2 - spread)
        if yaw > 0.0:  # rotors 2 and 4 speed up, 1 and 3 slow down
            yaw = max(min(yaw, high2 - collective - abs(roll), collective - abs(pitch) - low2), 0.0)
        else:  # rotors 1 and 3 speed up, 2 and 4 slow down
            yaw = min(max(yaw, collective + abs(pitch) - high2, low2 + abs(roll) - collective), 0.0)
    s1, s2, s3, s4 = _squares(collective, roll, pitch, yaw)
    # the clip only removes rounding: the squares are inside the range by construction
    out[0] = math.sqrt(min(max(s1, low2), high2))
    out[1] = math.sqrt(min(max(s2, low2), high2))
    out[2] = math.sqrt(min(max(s3, low2), high2))
    out[3] = math.sqrt(min(max(s4, low2), high2))
    return saturated
