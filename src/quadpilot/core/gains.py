"""Layout of the flat gain vector that the compiled controller reads.

Every controller class of :mod:`quadpilot.control` (the cascade, the geometric law, the PID and
the robust INDI law) packs its validated gains into one ``float64`` array of ``SIZE`` entries in
this order, so that a batch may mix the laws; ``LAW`` says which one a vector is for, and the
entries of the other laws are zero.  ``MAX_TILT``, ``OUTER_EVERY`` and ``IDEAL`` mean the same for
all; the INDI law reads the geometric law's four gains, with the same meaning.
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
LAW = 13  # LAW_CASCADE, LAW_GEOMETRIC, LAW_PID or LAW_INDI

# The geometric tracking law on SE(3) (quadpilot.core.geometric) and the INDI law
# (quadpilot.core.indi), gains per unit mass and inertia
GEOMETRIC_KX = 14  # desired acceleration per m of position error, 1/s² (Lee's k_x / m)
GEOMETRIC_KV = 15  # per m/s of velocity error, 1/s (k_v / m)
GEOMETRIC_KR = 16  # angular acceleration per unit of attitude error e_R, 1/s² (K_R = kr·J)
GEOMETRIC_KOMEGA = 17  # per rad/s of body-rate error, 1/s (K_Ω = komega·J)

TIME_STEP = 18  # s, the step the laws with memory (PID, INDI) integrate and differentiate over

# The PID law of the flight stacks (quadpilot.core.pid), gains per unit mass and inertia
PID_POSITION_KP = 19  # desired horizontal velocity per m of position error, 1/s
PID_POSITION_KP_VERTICAL = 20  # desired climb rate per m of altitude error, 1/s
PID_VELOCITY_KP = 21  # desired horizontal acceleration per m/s of velocity error, 1/s
PID_VELOCITY_KI = 22  # per m of integrated velocity error, 1/s²
PID_VELOCITY_KD = 23  # per m/s² of measured acceleration (filtered), dimensionless
PID_VELOCITY_KP_VERTICAL = 24  # the same three for the vertical axis
PID_VELOCITY_KI_VERTICAL = 25
PID_VELOCITY_KD_VERTICAL = 26
PID_VELOCITY_INTEGRAL_LIMIT = 27  # m/s², the largest the velocity integral may add per axis
PID_ATTITUDE_KP = 28  # desired roll and pitch rate per unit of attitude error, 1/s
PID_ATTITUDE_KP_YAW = 29  # desired yaw rate per unit of attitude error about z, 1/s
PID_RATE_KP = 30  # angular acceleration per rad/s of roll and pitch rate error, 1/s
PID_RATE_KI = 31  # per rad of integrated rate error, 1/s²
PID_RATE_KD = 32  # per rad/s² of measured angular acceleration (filtered), dimensionless
PID_RATE_KP_YAW = 33  # the same three about z
PID_RATE_KI_YAW = 34
PID_RATE_KD_YAW = 35
PID_RATE_INTEGRAL_LIMIT = 36  # rad/s², the largest the rate integral may add per axis
PID_DERIVATIVE_CUTOFF = 37  # Hz, the first-order low-pass on the measured derivatives

# The INDI law (quadpilot.core.indi): the geometric gains above, and its measurement filter
INDI_FILTER_CUTOFF = 38  # Hz, the first-order low-pass on the measured accelerations

SIZE = 39

LAW_CASCADE = 0.0
LAW_GEOMETRIC = 1.0
LAW_PID = 2.0
LAW_INDI = 3.0

# Entries of the controller's memory, carried from one block of steps to the next.
MEMORY_ROLL = 0  # desired roll held between outer-loop updates, rad
MEMORY_PITCH = 1  # desired pitch, rad
MEMORY_THRUST = 2  # commanded u1, N
MEMORY_COUNTDOWN = 3  # steps until the next outer-loop update
MEMORY_ROLL_RATE = 4  # desired roll rate fed forward, rad/s
MEMORY_PITCH_RATE = 5  # desired pitch rate fed forward, rad/s
MEMORY_THRUST_LIMITED = 6  # 1 when the held u1 was cut to what the rotors can give, else 0
MEMORY_STARTED = 7  # 1 once a law with memory (PID, INDI) has seen a state, else 0
MEMORY_SATURATED = 8  # 1 when that law's last output could not be given (actuate), else 0
# PID (quadpilot.core.pid)
MEMORY_VELOCITY_INTEGRAL = 9  # 3 entries, NED: what the velocity integral adds, m/s²
MEMORY_VELOCITY = 12  # 3: the NED velocity at the last step, m/s
MEMORY_ACCELERATION = 15  # 3: the measured NED acceleration, filtered, m/s²
MEMORY_RATE_INTEGRAL = 18  # 3, body: what the rate integral adds, rad/s²
MEMORY_RATE = 21  # 3: the body rates at the last step, rad/s
MEMORY_ANGULAR_ACCELERATION = 24  # 3: the measured angular acceleration, filtered, rad/s²
# INDI (quadpilot.core.indi): first-order low-passed measurements
MEMORY_FILTERED_VELOCITY = 27  # 3, NED, m/s
MEMORY_FILTERED_RATE = 30  # 3, body, rad/s
MEMORY_FILTERED_THRUST = 33  # 3: the rotors' thrust per unit mass, NED, m/s²
MEMORY_FILTERED_TORQUE = 36  # 3: the rotors' torque less the gyroscopic Ω × JΩ, body, N·m
MEMORY_FORCE_DISTURBANCE = 39  # 3: the force the model lacks, per unit mass, NED, m/s²
MEMORY_TORQUE_DISTURBANCE = 42  # 3: the torque the model lacks, body, N·m
MEMORY_INPUTS = 45  # 4: the last u1..u4 asked for (what an ideal vehicle then produced)
MEMORY_SIZE = 49
