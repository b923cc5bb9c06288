# The actuator mass model used by `spacebot size` to pick the lightest design.
# These are ASSUMPTIONS for illustration, not data of the paper's system: the paper
# gives no actuator masses.  Replace them with your own catalogue's numbers.
#  - jet_kg_per_N: a small bipropellant or cold-gas thruster with valve and
#    mounting, about 0.35 kg for a 10 N class unit.
#  - motor_kg_per_Nm: a space-rated joint actuator (motor, harmonic drive,
#    bearings, brake), about 1.5 kg for a 15 N m class joint.
jet_kg_per_N: 0.035
motor_kg_per_Nm: 0.1
