# The default dispersions of `spacebot montecarlo` (schema: DispersionConfig in
# spacebot/config/studies.py).  These are ASSUMPTIONS for illustration, typical of a
# preliminary design review, not data of the paper's system: replace them with
# your own spacecraft's error budget.  Spreads are standard deviations of
# Gaussians truncated at 3 sigma; a key left out keeps its default.
mass_fraction: 0.03            # each body's mass, relative
inertia_fraction: 0.05         # each body's rotational inertia, relative
com_offset_m: 0.005            # each body's centre of mass, per axis [m]
payload_mass_fraction: 0.03    # a task's payload's mass, relative, not mass_fraction
                               # (its inertia scales with it, times inertia_fraction)
payload_com_m: 0.01            # its centre of mass, per axis of E [m], not com_offset_m
jet_misalignment_rad: 0.0087   # each jet's direction (0.5 degrees)
jet_thrust_fraction: 0.02      # each jet's thrust per unit command, relative
failed_jet_probability: 0.0    # one jet silent in a run, unknown to the plan
jet_failure_probability: 0.0   # one jet stuck off in flight at a random time, replanned
control_rate_hz: 100.0         # the base hold's sampling rate [Hz]
attitude_bandwidth_rad_s: 4.0  # the base hold's PD bandwidth [rad/s]
joint_kp: 200.0                # joint PD on the planned angles [N m/rad]
joint_kd: 40.0                 # [N m s/rad]
sensor_delay_max_s: 0.02       # delay of the base pose and rate, uniform in [0, max]
attitude_noise_rad: 1.0e-4     # star tracker class, per axis and sample
position_noise_m: 1.0e-4       # relative navigation, per axis and sample
rate_noise_rad_s: 1.0e-5       # gyro, per axis and sample
velocity_noise_m_s: 1.0e-5     # per axis and sample
pwm_hz: null                   # on/off jets at this rate [Hz]; null: throttled
requirements:                  # a run succeeds when it meets all of them
  max_base_displacement_m: 2.0e-3
  max_base_rotation_rad: 2.0e-3
  max_path_error_m: 5.0e-3
  max_orientation_error_rad: 5.0e-3  # pose paths only (6/7-DOF arms)
