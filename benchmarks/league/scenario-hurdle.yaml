# The controller league's paper-hurdle: the paper's route with its hurdle in a 5 m/s west wind,
# with the preset's drag. The sweep (league-hurdle.yaml) sets the controller and the turbulence.
name: league-hurdle
vehicle: luukkonen2011                # the preset with its aerodynamics (Luukkonen's drag)
environment:
  gravity: 9.80665
  atmosphere: coesa76
  wind:
    speed: 5.0                        # m/s at 6.096 m (20 ft), about 5.5 m/s at 10 m
    from_direction: 270               # a west wind, blowing east (+y)
    shear: log
    turbulence: null                  # the sweep's grid sets it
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
simulation: {dt: 0.001, time_limit: 300}
