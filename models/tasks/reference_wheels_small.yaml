# The reference path, attitude held by small wheels: their momentum binds.
path:
  spline:
    waypoints:
      - [2.0, 1.0, -0.4]
      - [2.6, 0.6, -0.9]
      - [3.0, -0.1, -0.8]
      - [2.9, -0.5, -0.5]
elbow_sign: 1
mode: wheels
system: ../paper_system_wheels_small.yaml
