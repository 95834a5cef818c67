# Two hurdles one after the other on a 30 m leg, the second off to one side.
name: two-in-series
waypoints: [[0, 0, 10], [30, 0, 10]]
hurdles:
  - {name: first, vertices: [[7, -2], [10, -2], [10, 2], [7, 2]]}
  - {name: second, vertices: [[18, -1], [21, -1], [21, 3], [18, 3]]}
