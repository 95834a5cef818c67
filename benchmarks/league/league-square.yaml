# The controller league on paper-square (benchmarks/controller_league.py runs it): every controller
# in a 5 m/s mean wind, calm (no turbulence) and in MIL-F-8785C light, moderate and severe
# turbulence, 50 runs a cell. Run k of every cell flies the same turbulence.
scenario: scenario-square.yaml
runs: 50
seed: 2026
grid:
  controller.preset: [paper, pid, robust, geometric]
  environment.wind.turbulence: [null, light, moderate, severe]
