# The 7-DOF servicer of arm7_system.yaml (the same arm, spacecraft, jets and
# limits) with its two solar-array wings flexible: each wing is a body of its
# own on a torsional hinge at the root of its yoke, flapping out of the
# array's plane (about X_B).  The planners plan on the rigid model (the wings
# welded: their mass lumped into the spacecraft); the simulation flies the
# flexible one (`spacebot.system.appendages`).
#
# Sources of the numbers:
# - [GEOM] the wings' geometry of arm7_manipulator.sdf ([A-ARRAY]): 2.0 m x
#   0.8 m x 0.02 m panels on +-Y_B at x_B = -0.8 m, each on a 0.3 m yoke off
#   the bus side (y_B = +-0.5 m): the hinge is the yoke's root, the panel's
#   centre 1.3 m beyond it.
# - [A-MASS] assumption: 3 kg a wing (1.9 kg/m^2 over its 1.6 m^2, in the
#   class of rigid-panel small-satellite arrays), a uniform plate: central
#   inertia m (b^2, a^2, a^2 + b^2) / 12 with a = 0.8 m, b = 2.0 m.  The
#   wings' mass is their own, beyond the bus's 80 kg (here the bus of [T1]
#   carries no arrays of its own).
# - [A-MODE] assumption: a first out-of-plane mode of 0.5 Hz with the
#   spacecraft clamped and 0.5 % damping -- deployed arrays of spacecraft
#   have first modes of about 0.1-1 Hz and structural damping ratios of
#   0.1-1 %; 0.5 Hz sits inside both ranges for a wing of this size.
model: package://spacebot/arm7_manipulator.sdf
base_body: spacecraft
arm_joints: [shoulder_roll, shoulder_yaw, shoulder_pitch, elbow_pitch, wrist_pitch, wrist_yaw, wrist_roll]
end_effector_frame: end_effector
inverse_kinematics: newton
nominal_posture: [0.0, 0.3, -0.5, 1.2, 0.6, 0.2, 0.0]
jets:
  - {name: jet1, p_BJ: [0.0, 0.4, 0.0], direction_B: [1.0, 0.0, 0.0], min_force_N: -10.0, max_force_N: 10.0}
  - {name: jet2, p_BJ: [0.0, -0.4, 0.0], direction_B: [1.0, 0.0, 0.0], min_force_N: -10.0, max_force_N: 10.0}
  - {name: jet3, p_BJ: [0.0, 0.0, -0.4], direction_B: [0.0, 1.0, 0.0], min_force_N: -10.0, max_force_N: 10.0}
  - {name: jet4, p_BJ: [0.0, 0.0, 0.4], direction_B: [0.0, 1.0, 0.0], min_force_N: -10.0, max_force_N: 10.0}
  - {name: jet5, p_BJ: [-1.25, 0.0, 0.0], direction_B: [0.0, 0.0, 1.0], min_force_N: -10.0, max_force_N: 10.0}
  - {name: jet6, p_BJ: [1.25, 0.0, 0.0], direction_B: [0.0, 0.0, 1.0], min_force_N: -10.0, max_force_N: 10.0}
motors: []
appendages:
  - name: array_left
    body: spacecraft
    hinge_point_B_m: [-0.8, 0.5, 0.0]    # [GEOM]
    hinge_axis_B: [1.0, 0.0, 0.0]         # [GEOM] out of the panel's plane
    frequency_Hz: 0.5                     # [A-MODE]
    damping_ratio: 0.005                  # [A-MODE]
    mass_kg: 3.0                          # [A-MASS]
    com_B_m: [-0.8, 1.8, 0.0]             # [GEOM]
    inertia_kgm2: [1.0, 0.16, 1.16]       # [A-MASS]
  - name: array_right
    body: spacecraft
    hinge_point_B_m: [-0.8, -0.5, 0.0]
    hinge_axis_B: [1.0, 0.0, 0.0]
    frequency_Hz: 0.5
    damping_ratio: 0.005
    mass_kg: 3.0
    com_B_m: [-0.8, -1.8, 0.0]
    inertia_kgm2: [1.0, 0.16, 1.16]
