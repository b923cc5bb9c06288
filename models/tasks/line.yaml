# The example line of the command-line examples (README): a straight-line move.
path:
  line: {start: [2.0, 0.5, -0.6], end: [2.6, -0.5, -0.8]}
elbow_sign: 1
limits: {jet_force_N: 10.0, motor_torque_Nm: 15.0}
