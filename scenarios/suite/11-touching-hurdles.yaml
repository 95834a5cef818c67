# Two blocks that touch and a third that overlaps them: they are avoided as one.
name: touching-hurdles
waypoints: [[0, 0, 10], [25, 0, 10]]
hurdles:
  - {name: a, vertices: [[8, -3], [11, -3], [11, 0], [8, 0]]}
  - {name: b, vertices: [[8, 0], [11, 0], [11, 3], [8, 3]]}
  - {name: c, vertices: [[10, -1], [14, -1], [14, 5], [10, 5]]}
