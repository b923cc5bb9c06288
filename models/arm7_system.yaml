# A 7-DOF servicing arm (arm7_manipulator.sdf; its masses, inertias and
# joint limits, with their sources, are written there) on the paper's
# spacecraft, with the paper's six two-way jets: the same layout and limits as
# paper_system.yaml (jets at +-dy = 0.4 m on Y_B, +-dz = 0.4 m on Z_B,
# +-dx = 1.25 m on X_B; |F| <= 10 N, the paper's).
model: package://spacebot/arm7_manipulator.sdf
base_body: spacecraft
arm_joints: [shoulder_roll, shoulder_yaw, shoulder_pitch, elbow_pitch, wrist_pitch, wrist_yaw, wrist_roll]
end_effector_frame: end_effector
# Any arm: Newton's method on the end-effector pose (spacebot.kinematics.pose).
inverse_kinematics: newton
# The arm's nominal posture [rad] (assumption: elbow bent, wrist off its
# singularities): the inverse kinematics' start near S = 0 and the target of
# the "posture" redundancy objective.
nominal_posture: [0.0, 0.3, -0.5, 1.2, 0.6, 0.2, 0.0]
jets:
  - {name: jet1, p_BJ: [0.0, 0.4, 0.0], direction_B: [1.0, 0.0, 0.0], min_force_N: -10.0, max_force_N: 10.0}
  - {name: jet2, p_BJ: [0.0, -0.4, 0.0], direction_B: [1.0, 0.0, 0.0], min_force_N: -10.0, max_force_N: 10.0}
  - {name: jet3, p_BJ: [0.0, 0.0, -0.4], direction_B: [0.0, 1.0, 0.0], min_force_N: -10.0, max_force_N: 10.0}
  - {name: jet4, p_BJ: [0.0, 0.0, 0.4], direction_B: [0.0, 1.0, 0.0], min_force_N: -10.0, max_force_N: 10.0}
  - {name: jet5, p_BJ: [-1.25, 0.0, 0.0], direction_B: [0.0, 0.0, 1.0], min_force_N: -10.0, max_force_N: 10.0}
  - {name: jet6, p_BJ: [1.25, 0.0, 0.0], direction_B: [0.0, 0.0, 1.0], min_force_N: -10.0, max_force_N: 10.0}
motors: []
