# A square turned by 30°, centred on a diagonal leg.
name: rotated-block-diagonal
waypoints: [[0, 0, 10], [20, 20, 10]]
hurdles:
  - name: rotated
    vertices: [[10.732, 7.268], [12.732, 10.732], [9.268, 12.732], [7.268, 9.268]]
