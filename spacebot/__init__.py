"""spacebot: time-optimal motion of space manipulators under jet and motor limits.

Reproduces and extends Dubowsky, Vance & Torres, "The Control of Space
Manipulators Subject to Spacecraft Attitude Control Saturation Limits".
"""

__version__ = "0.1.0"
