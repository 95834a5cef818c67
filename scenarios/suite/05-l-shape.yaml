# An L whose inside corner faces the vehicle: flying into the corner is a dead end.
name: l-shape
waypoints: [[0, 0, 10], [24, 0, 10]]
hurdles:
  - name: L
    vertices: [[10, -6], [12, -6], [12, 4], [6, 4], [6, 2], [10, 2]]
