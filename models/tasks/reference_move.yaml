# The reference task's ends as a move: spacebot finds the path.  The tip
# starts and ends where the reference spline does (elbow_sign +1), keeping
# 5 cm from the spacecraft and between the links.
move:
  start: {point: [2.0, 1.0, -0.4]}
  goal: {point: [2.9, -0.5, -0.5]}
elbow_sign: 1
clearance_m: 0.05
