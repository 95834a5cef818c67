"""Layout of the flat parameter vector that the compiled kernels read.

The friendly, validated objects (:class:`quadpilot.Vehicle`, :class:`quadpilot.Environment`, its
:class:`quadpilot.Wind`, the vehicle's :class:`quadpilot.Aerodynamics`) are packed into one
``float64`` array so that a kernel takes plain numbers and a batch of vehicles is a 2-D array.
The indices below are the only place that knows the order.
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

# The ground and what the vehicle may touch
GROUND = 13  # 1 = a flat ground at altitude 0 (NED z = 0), 0 = none
BODY_RADIUS = 14  # m: the sphere (arm + propeller) that may not touch a hurdle
CRASH_SPEED = 15  # m/s: touching the ground faster than this is a crash
CRASH_TILT_COS = 16  # cos of the largest tilt at which the vehicle may touch the ground

# Aerodynamics (ARCHITECTURE §6), sea-level values scaled with density like b and d
AERODYNAMICS = 17  # 0 = the paper's drag-free model, 1 = the terms below act
BODY_DRAG_X = 18  # cx, N·s²/m²: parasitic drag D = −|va|·diag(cx, cy, cz)·va
BODY_DRAG_Y = 19
BODY_DRAG_Z = 20
ROTOR_DRAG = 21  # kd, N·s/m per rad/s: H-force −Ω·kd·(in-plane local airspeed)
INDUCED_DRAG = 22  # kz, N·s/m per rad/s: −Ω·kz·(axial local airspeed)
TRANSLATIONAL_LIFT = 23  # kh, N·s²/m²: extra thrust kh·|in-plane local airspeed|²
FLAPPING = 24  # kflap, N·m·s/m per rad/s: moment −kflap·Ω·(v_i × n̂)

# How the attitude is integrated (quadpilot.core.state)
ATTITUDE = 25  # ATTITUDE_QUATERNION (any attitude) or ATTITUDE_EULER (the paper's eq. 2)

# Wind (ARCHITECTURE §6): the air's velocity, NED, where it moves to
WIND = 26  # 0 = still air (nothing below is read), 1 = the air moves
WIND_SHEAR = 27  # 0 = the mean wind is the same at every height, 1 = MIL-F-8785C log law
WIND_NORTH = 28  # m/s: the mean wind (at the reference height with the log law)
WIND_EAST = 29
WIND_DOWN = 30
WIND_REFERENCE_HEIGHT = 31  # m above the ground (altitude 0)
WIND_ROUGHNESS = 32  # z0, m
TURBULENCE = 33  # 0 = none, 1 = MIL-F-8785C low altitude from W20, 2 = explicit σ and L
TURBULENCE_W20 = 34  # m/s: the wind speed at 20 ft that sets the intensity (mode 1)
TURBULENCE_SIGMA_U = 35  # m/s, mode 2
TURBULENCE_SIGMA_V = 36
TURBULENCE_SIGMA_W = 37
TURBULENCE_SCALE_U = 38  # m, mode 2
TURBULENCE_SCALE_V = 39
TURBULENCE_SCALE_W = 40
FROZEN_SPEED_FLOOR = 41  # m/s: the least speed through the frozen turbulence field
SEED_HIGH = 42  # the turbulence stream's 64-bit key, as two exact 32-bit halves
SEED_LOW = 43
GUST_COUNT = 44  # gusts in the table below
GUSTS = 45  # GUST_COUNT rows of GUST_SIZE: [start s, duration s, north, east, down m/s]
GUST_SIZE = 5
MAX_GUSTS = 16


# Sensors and the estimator (ARCHITECTURE §7, quadpilot.core.sensors): nothing below is read when
# SENSING is 0 (the controller reads the true state and nothing is sampled)
SENSING = GUSTS + GUST_SIZE * MAX_GUSTS  # 1 = the sensors are sampled every step
ESTIMATOR = SENSING + 1  # ESTIMATOR_IDEAL, ESTIMATOR_EKF or ESTIMATOR_COMPLEMENTARY
SENSOR_SEED_HIGH = SENSING + 2  # the sensors' 64-bit key, as two exact 32-bit halves
SENSOR_SEED_LOW = SENSING + 3
IMU_RATE = SENSING + 4  # Hz, 0 = every step
GYRO_NOISE_DENSITY = SENSING + 5  # rad/s/√Hz
ACCEL_NOISE_DENSITY = SENSING + 6  # m/s²/√Hz
GYRO_BIAS_RANDOM_WALK = SENSING + 7  # rad/s²/√Hz
ACCEL_BIAS_RANDOM_WALK = SENSING + 8  # m/s³/√Hz
GYRO_INITIAL_BIAS = SENSING + 9  # rad/s, 1σ per axis
ACCEL_INITIAL_BIAS = SENSING + 10  # m/s², 1σ per axis
GPS_RATE = SENSING + 11  # Hz
GPS_HORIZONTAL_NOISE = SENSING + 12  # m, 1σ per axis
GPS_VERTICAL_NOISE = SENSING + 13  # m, 1σ
GPS_VELOCITY_NOISE = SENSING + 14  # m/s, 1σ per axis
GPS_CORRELATION_TIME = SENSING + 15  # s, 0 = white position error
GPS_DELAY = SENSING + 16  # s
BARO_RATE = SENSING + 17  # Hz
BARO_NOISE = SENSING + 18  # m, 1σ
BARO_DRIFT = SENSING + 19  # m/√s
MAGNETOMETER_RATE = SENSING + 20  # Hz
MAGNETOMETER_NOISE = SENSING + 21  # rad, 1σ
COVARIANCE_PERIOD = SENSING + 22  # s: the EKF propagates its covariance this often
INITIAL_ATTITUDE_ERROR = SENSING + 23  # rad: roll, pitch and yaw the estimate starts off by
GPS_OUTAGE_COUNT = SENSING + 26  # outages in the table below
GPS_OUTAGES = SENSING + 27  # GPS_OUTAGE_COUNT rows of [start s, end s]
MAX_GPS_OUTAGES = 16

SIZE = GPS_OUTAGES + 2 * MAX_GPS_OUTAGES

ESTIMATOR_IDEAL = 0.0
ESTIMATOR_EKF = 1.0
ESTIMATOR_COMPLEMENTARY = 2.0

ATTITUDE_QUATERNION = 0.0
ATTITUDE_EULER = 1.0

ATMOSPHERE_NONE = 0.0
ATMOSPHERE_COESA76 = 1.0
