"""Layout of the flat gain vector that the compiled controller reads.

:class:`quadpilot.Controller` packs its validated gains into one ``float64`` array in this order.
"""

ROLL_KP = 0  # N·m/rad
ROLL_KD = 1  # N·m·s/rad
PITCH_KP = 2
PITCH_KD = 3
YAW_KP = 4
YAW_KD = 5
POSITION_KP = 6  # desired horizontal acceleration per metre of error, 1/s²
POSITION_KD = 7  # per m/s of measured velocity, 1/s
MAX_TILT = 8  # rad, limit on the desired roll and pitch
ALTITUDE_KP = 9  # desired vertical acceleration per metre of error, 1/s²
ALTITUDE_KD = 10  # per m/s of measured climb rate, 1/s
OUTER_EVERY = 11  # the position loop runs every this many steps (≥ 1)
IDEAL = 12  # 1 = apply u1..u4 exactly, no rotors, no limits

SIZE = 13

# Entries of the controller's memory, carried from one block of steps to the next.
MEMORY_ROLL = 0  # desired roll held between outer-loop updates, rad
MEMORY_PITCH = 1  # desired pitch, rad
MEMORY_THRUST = 2  # commanded u1, N
MEMORY_COUNTDOWN = 3  # steps until the next outer-loop update
MEMORY_ROLL_RATE = 4  # desired roll rate fed forward, rad/s
MEMORY_PITCH_RATE = 5  # desired pitch rate fed forward, rad/s
MEMORY_THRUST_LIMITED = 6  # 1 when the held u1 was cut to what the rotors can give, else 0
MEMORY_SIZE = 7
