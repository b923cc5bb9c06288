# A pose path for the 7-DOF servicing arm (arm7_system.yaml): the tool
# sweeps 2.09 m down and across the front of the spacecraft, turning through
# a C2 spline on SO(3) between four key orientations (roll-pitch-yaw, in B).
system: ../arm7_system.yaml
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
# How the 7th joint is spent: "reaction" (least base reaction, Nenchev's
# reaction null space) or "posture" (stay near the nominal posture).
redundancy: reaction
