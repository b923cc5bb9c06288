# The paper's spacecraft and arm with three larger reaction wheels (mode wheels).
# Wheel class: Honeywell HR16-100's momentum (100 N m s at 6000 rpm) with five
# times the HR16's 0.2 N m of torque, 1.0 N m: an assumption for a larger
# (e.g. high-torque) wheel class, not a catalogue item.
model: package://spacebot/space_manipulator.sdf
base_body: spacecraft
arm_joints: [phi4, phi5, phi6]
end_effector_frame: end_effector
inverse_kinematics: paper_closed_form
jets:
  - {name: jet1, p_BJ: [0.0, 0.4, 0.0], direction_B: [1.0, 0.0, 0.0], min_force_N: -10.0, max_force_N: 10.0}
  - {name: jet2, p_BJ: [0.0, -0.4, 0.0], direction_B: [1.0, 0.0, 0.0], min_force_N: -10.0, max_force_N: 10.0}
  - {name: jet3, p_BJ: [0.0, 0.0, -0.4], direction_B: [0.0, 1.0, 0.0], min_force_N: -10.0, max_force_N: 10.0}
  - {name: jet4, p_BJ: [0.0, 0.0, 0.4], direction_B: [0.0, 1.0, 0.0], min_force_N: -10.0, max_force_N: 10.0}
  - {name: jet5, p_BJ: [-1.25, 0.0, 0.0], direction_B: [0.0, 0.0, 1.0], min_force_N: -10.0, max_force_N: 10.0}
  - {name: jet6, p_BJ: [1.25, 0.0, 0.0], direction_B: [0.0, 0.0, 1.0], min_force_N: -10.0, max_force_N: 10.0}
motors: []
reaction_wheels:
  - {name: rw_x, axis_B: [1, 0, 0], max_torque_Nm: 1.0, max_momentum_Nms: 100.0, max_speed_rad_s: 628.3}
  - {name: rw_y, axis_B: [0, 1, 0], max_torque_Nm: 1.0, max_momentum_Nms: 100.0, max_speed_rad_s: 628.3}
  - {name: rw_z, axis_B: [0, 0, 1], max_torque_Nm: 1.0, max_momentum_Nms: 100.0, max_speed_rad_s: 628.3}
