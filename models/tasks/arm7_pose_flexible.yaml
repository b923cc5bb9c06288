# The 7-DOF servicer's pose path (arm7_pose.yaml) on the servicer with its
# solar-array wings flexible (arm7_flexible_system.yaml), free-floating: the
# jets off, the spacecraft turning in reaction to the arm -- what rings the
# wings up.  Planned on the rigid model (the wings welded), simulated on the
# flexible one (their deflections and residual vibration in simulate --json).
system: ../arm7_flexible_system.yaml
mode: free
path:
  spline:
    waypoints:
      - [3.35, 0.6, -0.54]
      - [3.0, 0.9, -0.9]
      - [2.6, 0.5, -1.2]
      - [2.4, -0.2, -1.0]
orientation:
  interpolation: spline
  keys:
    - {rpy_rad: [0.6, 1.2, 0.9]}
    - {rpy_rad: [0.4, 1.0, 0.6]}
    - {rpy_rad: [0.2, 0.8, 0.3]}
    - {rpy_rad: [0.0, 0.7, 0.0]}
redundancy: reaction
