# The reference task for the paper's example.  The paper's Fig. 3 path is not
# given; this is a 3-D end-effector path of 2.28 m in front of the spacecraft on
# which, as in the paper, the jets bind and the motors stay well below 15 N m.
path:
  spline:
    waypoints:
      - [2.0, 1.0, -0.4]
      - [2.6, 0.6, -0.9]
      - [3.0, -0.1, -0.8]
      - [2.9, -0.5, -0.5]
elbow_sign: 1
