# The 7-DOF servicing arm's pose-to-pose move: from the start of the shipped
# pose path (arm7_pose.yaml) to its end; spacebot finds the path.  The ends'
# joint angles come from the arm's pose inverse kinematics near its nominal
# posture; the motion keeps 5 cm from the spacecraft, its arrays and antenna.
system: ../arm7_system.yaml
move:
  start: {pose: {position: [3.35, 0.6, -0.54], rpy_rad: [0.6, 1.2, 0.9]}}
  goal: {pose: {position: [2.4, -0.2, -1.0], rpy_rad: [0.0, 0.7, 0.0]}}
clearance_m: 0.05
