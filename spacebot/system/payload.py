"""A payload rigidly held at the end effector: a body welded to E in the plant.

A task's `payload` (`spacebot.config.task.PayloadConfig`, checked there) becomes
a `Payload`, and `spacebot.system.model.AddSpaceRobot` welds it to the end
effector frame E as one more rigid body of the robot's model instance.  So
everything that reads the plant -- the path dynamics, both planners, `check`,
the simulation in every variant, sizing, Monte Carlo -- sees its mass and
inertia, with no code of its own.  Where the plant has a SceneGraph (the
clearance scene, `spacebot.geometry.scene`), its shape is registered there too,
for collision queries and pictures.

The payload's body frame P sits at its centre of mass with E's axes:
X_EP = (I, com_E).  Its inertia is given about that point, in E.
"""

from __future__ import annotations

import dataclasses
from typing import Optional

import numpy as np
from pydrake.geometry import Box, Cylinder, Sphere
from pydrake.math import RigidTransform
from pydrake.multibody.plant import CoulombFriction, MultibodyPlant
from pydrake.multibody.tree import RotationalInertia, SpatialInertia, UnitInertia

# The payload's colour in pictures (RGBA).
PAYLOAD_RGBA = (0.2, 0.6, 0.85, 1.0)


@dataclasses.dataclass(frozen=True)
class Payload:
    """mass_kg [kg]; com_E_m (3,) [m]; inertia_kgm2 (3, 3) about the centre of
    mass, in E [kg m^2]; shape: ("box", (x, y, z)), ("sphere", (r,)) or
    ("cylinder", (r, length)) at the centre of mass, or None; name."""

    mass_kg: float
    com_E_m: tuple
    inertia_kgm2: tuple
    shape: Optional[tuple] = None
    name: str = "payload"

    @property
    def inertia(self) -> np.ndarray:
        return np.array(self.inertia_kgm2, dtype=float)

    def WithMass(self, mass_kg: float) -> "Optional[Payload]":
        """The same body with another mass (its inertia scales with it: the
        same shape and mass distribution); None for mass 0 (no payload)."""
        if mass_kg == 0.0:
            return None
        scale = mass_kg / self.mass_kg if self.mass_kg > 0 else 0.0
        return dataclasses.replace(
            self, mass_kg=float(mass_kg),
            inertia_kgm2=_tuple2(self.inertia * scale))

    def DrakeShape(self):
        """The shape as a Drake geometry Shape (None: no shape)."""
        if self.shape is None:
            return None
        kind, size = self.shape
        if kind == "box":
            return Box(*size)
        if kind == "sphere":
            return Sphere(size[0])
        return Cylinder(size[0], size[1])

    def Describe(self) -> str:
        """One line: the name, mass and centre of mass."""
        com = ", ".join(f"{x:g}" for x in self.com_E_m)
        return f"{self.name}: {self.mass_kg:g} kg at [{com}] m in E"


def _tuple2(matrix) -> tuple:
    return tuple(tuple(float(x) for x in row) for row in np.asarray(matrix))


def MakePayload(config, mass_kg: Optional[float] = None) -> Optional[Payload]:
    """The `Payload` of a checked `PayloadConfig` (None: none), its mass
    replaced by mass_kg when given (`Payload.WithMass`; 0: none).  With no
    config and a mass, a point mass at E."""
    if config is None:
        if mass_kg is None or mass_kg == 0.0:
            return None
        return Payload(float(mass_kg), (0.0, 0.0, 0.0), _tuple2(np.zeros((3, 3))))
    inertia = np.asarray(config.inertia_kgm2, dtype=float)
    if inertia.ndim == 1:
        inertia = np.diag(inertia)
    shape = None
    if config.shape is not None:
        for kind in ("box", "sphere", "cylinder"):
            value = getattr(config.shape, kind)
            if value is not None:
                shape = (kind, tuple(float(x) for x in np.atleast_1d(value)))
    payload = Payload(
        mass_kg=float(config.mass_kg),
        com_E_m=tuple(float(x) for x in config.com_E_m),
        inertia_kgm2=_tuple2(inertia), shape=shape, name=config.name)
    if mass_kg is not None:
        return payload.WithMass(float(mass_kg))
    return payload if payload.mass_kg > 0.0 or payload.shape is not None else None


def AddPayloadBody(plant: MultibodyPlant, frame_E, payload: Payload, model_instance):
    """Adds the payload to a plant that is not finalized: a rigid body in
    model_instance welded to frame_E at its centre of mass, and its shape
    (collision and visual) where plant has a SceneGraph.  Returns the body."""
    inertia = RotationalInertia(*np.diag(payload.inertia),
                                payload.inertia[0, 1], payload.inertia[0, 2],
                                payload.inertia[1, 2])
    if payload.mass_kg > 0.0:
        m = payload.mass_kg
        M = SpatialInertia(m, np.zeros(3),
                           UnitInertia(*(np.array(inertia.get_moments()) / m),
                                       *(np.array(inertia.get_products()) / m)))
    else:
        M = SpatialInertia.Zero()
    body = plant.AddRigidBody(payload.name, model_instance, M)
    plant.WeldFrames(frame_E, body.body_frame(), RigidTransform(np.array(payload.com_E_m)))
    shape = payload.DrakeShape()
    if shape is not None and plant.geometry_source_is_registered():
        plant.RegisterCollisionGeometry(body, RigidTransform(), shape, payload.name,
                                        CoulombFriction(0.5, 0.5))
        plant.RegisterVisualGeometry(body, RigidTransform(), shape, payload.name,
                                     np.array(PAYLOAD_RGBA))
    return body
