# A straight line fixed in space (the frame of the spacecraft's start pose),
# flown with the jets off: the arm makes up for the base's motion.
path:
  line: {start: [2.0, 0.5, -0.6], end: [2.6, -0.5, -0.8]}
elbow_sign: 1
mode: free
frame: inertial
