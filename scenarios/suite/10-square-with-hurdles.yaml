# The paper's square route with hurdles on three of its legs.
name: square-with-hurdles
waypoints: [[0, 0, 10], [20, 0, 10], [20, 20, 10], [0, 20, 10], [0, 0, 10]]
hurdles:
  - {name: north-leg, vertices: [[8, -2], [12, -2], [12, 2], [8, 2]]}
  - {name: east-leg, vertices: [[18, 9], [22, 9], [22, 11], [18, 11]]}
  - {name: south-leg, vertices: [[9, 19], [11, 19], [11, 22], [9, 22]]}
