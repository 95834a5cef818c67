# A long wall across the leg with a 4 m gap off to one side of the line.
name: wall-with-gap
waypoints: [[0, 0, 10], [20, 0, 10]]
hurdles:
  - {name: wall-left, vertices: [[10, -15], [11, -15], [11, 3], [10, 3]]}
  - {name: wall-right, vertices: [[10, 7], [11, 7], [11, 20], [10, 20]]}
