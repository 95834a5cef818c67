# A hurdle just after a turn: the second leg meets it 3 m after the corner.
name: hurdle-after-turn
waypoints: [[0, 0, 10], [15, 0, 10], [15, 15, 10]]
hurdles:
  - {name: corner-block, vertices: [[13, 3], [17, 3], [17, 6], [13, 6]]}
