"""Layout of the flat parameter vector that the compiled kernels read.

The friendly, validated objects (:class:`quadpilot.Vehicle`, :class:`quadpilot.Environment`) are
packed into one ``float64`` array so that a kernel takes plain numbers and a batch of vehicles is a
2-D array.  The indices below are the only place that knows the order.
"""

MASS = 0  # m, kg
ARM_LENGTH = 1  # l, m: centre of mass to rotor axis
THRUST_COEFFICIENT = 2  # b, N·s² at sea-level density
DRAG_COEFFICIENT = 3  # d, N·m·s² at sea-level density
IXX = 4  # kg·m²
IYY = 5
IZZ = 6
ROTOR_SPEED_MIN = 7  # rad/s
ROTOR_SPEED_MAX = 8  # rad/s, +inf when unlimited
MOTOR_TIME_CONSTANT = 9  # s, 0 = rotors reach the command at once
GRAVITY = 10  # m/s²
ATMOSPHERE = 11  # 0 = constant sea-level density, 1 = US Standard Atmosphere 1976
ORIGIN_ELEVATION = 12  # m, height of the NED origin (z = 0) above mean sea level

SIZE = 13

ATMOSPHERE_NONE = 0.0
ATMOSPHERE_COESA76 = 1.0
