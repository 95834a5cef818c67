# The estimator league's scenario (league-estimator.yaml): paper-hurdle with the preset's drag in a
# 5 m/s mean wind from the west with moderate turbulence, flown on typical sensors (a consumer
# flight controller and GPS, docs/sensors.md). The sweep's grid sets the controller and what it
# flies on.
name: league-estimator
vehicle: luukkonen2011                # the preset with its aerodynamics (Luukkonen's drag)
environment:
  gravity: 9.80665
  atmosphere: coesa76
  wind:
    speed: 5.0                        # m/s at 6.096 m (20 ft), about 5.5 m/s at 10 m
    from_direction: 270               # a west wind, blowing east (+y)
    shear: log
    turbulence: moderate              # MIL-F-8785C, W20 = 30 knots
start: [0, 0, 0]
waypoints:
  - [0, 0, 10]
  - [20, 0, 10]
  - [20, 20, 10]
  - [0, 20, 10]
  - [0, 0, 10]
hurdles:
  - {name: wall, vertices: [[9.5, -3], [10.5, -3], [10.5, 3], [9.5, 3]]}
avoidance: {method: geometric, lookahead: 5.0, clearance: 1.0}
guidance: {cruise_speed: 2.0, acceptance_radius: 0.3, hold: 0.0}
controller: {preset: paper}
sensors: typical                      # seeded per replicate by the sweep
estimator: {type: ideal}              # the sweep's grid sets it
simulation: {dt: 0.001, time_limit: 300}
