# A U with its opening facing the vehicle: the leg runs straight into the pocket.
name: u-shape
waypoints: [[0, 0, 10], [24, 0, 10]]
hurdles:
  - name: U
    vertices: [[6, -4], [14, -4], [14, 4], [6, 4], [6, 2.5], [12, 2.5], [12, -2.5], [6, -2.5]]
