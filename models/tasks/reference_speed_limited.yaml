# The reference path, jets off, joints limited to 1 rad/s: a joint speed binds.
path:
  spline:
    waypoints:
      - [2.0, 1.0, -0.4]
      - [2.6, 0.6, -0.9]
      - [3.0, -0.1, -0.8]
      - [2.9, -0.5, -0.5]
elbow_sign: 1
mode: free
system: ../paper_system_speed_limited.yaml
