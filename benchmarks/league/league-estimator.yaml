# The estimator league (benchmarks/controller_league.py --league estimator runs it): paper-hurdle in
# a 5 m/s mean wind with moderate turbulence on typical sensors, the two controllers that hold
# against that wind (the paper's cascade is blown off the route on the truth already: see the
# hurdle league) each flying on the truth (ideal), the EKF and the complementary filter, 50 runs
# a cell. Run k of every cell flies the same turbulence and the same sensor noise.
scenario: scenario-estimator.yaml
runs: 50
seed: 2026
grid:
  controller.preset: [pid, robust]
  estimator.type: [ideal, ekf, complementary]
