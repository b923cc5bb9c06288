# The space manipulator system of Dubowsky, Vance & Torres (Table I), its joints
# limited to 1.0 rad/s (an assumption, in space_manipulator_speed_limited.sdf).
# The robot (masses, inertias, lengths, joint axes, motor effort limits) lives in
# the SDFormat file; this file names its parts and holds the reaction jets.
# Layout of the jets (spacebot's assumption; the paper gives eq. 6 only):
# jets at +-dy = 0.4 m on Y_B, +-dz = 0.4 m on Z_B, +-dx = 1.25 m on X_B.
model: package://spacebot/space_manipulator_speed_limited.sdf
base_body: spacecraft
arm_joints: [phi4, phi5, phi6]
end_effector_frame: end_effector
# The paper's arm has a closed-form inverse kinematics (roll + planar 2-link).
inverse_kinematics: paper_closed_form
jets:
  - {name: jet1, p_BJ: [0.0, 0.4, 0.0], direction_B: [1.0, 0.0, 0.0], min_force_N: -10.0, max_force_N: 10.0}
  - {name: jet2, p_BJ: [0.0, -0.4, 0.0], direction_B: [1.0, 0.0, 0.0], min_force_N: -10.0, max_force_N: 10.0}
  - {name: jet3, p_BJ: [0.0, 0.0, -0.4], direction_B: [0.0, 1.0, 0.0], min_force_N: -10.0, max_force_N: 10.0}
  - {name: jet4, p_BJ: [0.0, 0.0, 0.4], direction_B: [0.0, 1.0, 0.0], min_force_N: -10.0, max_force_N: 10.0}
  - {name: jet5, p_BJ: [-1.25, 0.0, 0.0], direction_B: [0.0, 0.0, 1.0], min_force_N: -10.0, max_force_N: 10.0}
  - {name: jet6, p_BJ: [1.25, 0.0, 0.0], direction_B: [0.0, 0.0, 1.0], min_force_N: -10.0, max_force_N: 10.0}
# Optional torque-speed lines, |tau| <= tau_max (1 - |omega| / free_speed), per joint.
# The paper's motors have none (free speed infinite).
motors: []
