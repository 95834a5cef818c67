# A 4 m square block centred on a leg due north.
name: block-across-leg
waypoints: [[0, 0, 10], [20, 0, 10]]
hurdles:
  - {name: block, vertices: [[8, -2], [12, -2], [12, 2], [8, 2]]}
