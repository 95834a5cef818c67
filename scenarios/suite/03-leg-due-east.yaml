# A leg due east (x constant: the paper's path gradient is undefined) across a block.
name: leg-due-east
waypoints: [[0, 0, 10], [0, 20, 10]]
hurdles:
  - {name: block, vertices: [[-1.5, 9], [1.5, 9], [1.5, 11], [-1.5, 11]]}
