"""Plus-configuration rotor mixing (paper eqs. 11–13, corrected) and its inverse.

Rotor 1 is at the front (+x body), 2 on the right (+y), 3 at the back, 4 on the left; 1 and 3 spin
one way, 2 and 4 the other.  With ``s_i = Ω_i²``:

    u1 = b (s1 + s2 + s3 + s4)          total thrust, N, along −z body
    u2 = b l (s4 − s2)                   roll torque, N·m   (right rotor faster → roll left)
    u3 = b l (s1 − s3)                   pitch torque, N·m  (front rotor faster → nose up)
    u4 = d (−s1 + s2 − s3 + s4)          yaw torque, N·m

This module is the only place that writes either direction down.
"""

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
    collective = u1 / (4.0 * thrust)
    roll = u2 / (2.0 * thrust * arm)
    pitch = u3 / (2.0 * thrust * arm)
    yaw = u4 / (4.0 * drag)
    return (
        collective + pitch - yaw,
        collective - roll + yaw,
        collective - pitch - yaw,
        collective + roll + yaw,
    )
