"""Drake's own Toppra on the cases its class accepts, for cross-checks.

Drake's `Toppra` takes a joint-space path q(u) and a plant and constrains that
plant's generalized forces.  Our free-floating robot's base rows are jet
wrenches, which Toppra cannot limit, so the case it accepts is the arm on a
welded base with joint-torque limits: the arm rows of our base-stationary
dynamics equal a welded-base model's inverse dynamics exactly.
"""

from __future__ import annotations

import os

import numpy as np
from pydrake.multibody.optimization import (
    Toppra,
    ToppraDiscretization,
)
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.polynomial import Polynomial
from pydrake.trajectories import PiecewisePolynomial

from spacebot.config.files import resolve_url
from spacebot.core.errors import ConfigError, InfeasibleError
from spacebot.path.curves import SplinePath
from spacebot.system.model import ConfigureParser, SpaceRobot
from spacebot.system.payload import AddPayloadBody


def MakeWeldedArmPlant(robot: SpaceRobot) -> MultibodyPlant:
    """The robot's SDFormat arm (and payload) with its base welded to the
    world, zero gravity."""
    plant = MultibodyPlant(time_step=0.0)
    parser = Parser(plant)
    ConfigureParser(parser)
    model = resolve_url(
        robot.config.model, relative_to=os.path.dirname(os.path.abspath(robot.system_file))
    )
    parser.AddModels(os.fspath(model))
    plant.WeldFrames(
        plant.world_frame(), plant.GetBodyByName(robot.base_body.name()).body_frame()
    )
    plant.mutable_gravity_field().set_gravity_vector(np.zeros(3))
    if robot.payload is not None:
        base = plant.GetBodyByName(robot.base_body.name())
        AddPayloadBody(plant, plant.GetFrameByName(robot.config.end_effector_frame),
                       robot.payload, base.model_instance())
    plant.Finalize()
    return plant


def JointPathPolynomial(path: SplinePath) -> PiecewisePolynomial:
    """The exact Drake polynomial q(u) of a joint-space spline (u: its knots)."""
    if path.space != "joint":
        raise ConfigError("Drake's Toppra cross-check takes a joint-space path")
    spline = path.spline
    breaks = spline.x
    pieces = []
    for i in range(len(breaks) - 1):
        c = spline.c[:, i, :]  # (4, d), highest power first, in (u - u_i)
        pieces.append(
            np.array([[Polynomial(list(c[::-1, j]))] for j in range(c.shape[1])])
        )
    return PiecewisePolynomial(pieces, list(breaks))


def SolveDrakeToppra(
    robot: SpaceRobot,
    path: SplinePath,
    motor_torque_Nm: float | None = None,
    num_points: int = 1000,
    discretization: str = "collocation",
    gridpoints: np.ndarray | None = None,
) -> float:
    """The optimal time [s] Drake's Toppra finds for a joint-space path under
    symmetric joint-torque limits (the model's, or motor_torque_Nm).

    gridpoints: Toppra's grid in the spline parameter u; default num_points
    uniform in u."""
    plant = MakeWeldedArmPlant(robot)
    q_u = JointPathPolynomial(path)
    if gridpoints is None:
        gridpoints = np.linspace(q_u.start_time(), q_u.end_time(), num_points)
    toppra = Toppra(q_u, plant, gridpoints)
    tau = robot.motor_max_Nm if motor_torque_Nm is None else np.full(
        robot.num_arm_joints, motor_torque_Nm
    )
    kind = {
        "collocation": ToppraDiscretization.kCollocation,
        "interpolation": ToppraDiscretization.kInterpolation,
    }[discretization]
    toppra.AddJointTorqueLimit(-tau, tau, kind)
    s_t = toppra.SolvePathParameterization()
    if s_t is None:
        raise InfeasibleError("Drake's Toppra found no parameterization")
    return float(s_t.end_time())


__all__ = ["JointPathPolynomial", "MakeWeldedArmPlant", "SolveDrakeToppra"]
