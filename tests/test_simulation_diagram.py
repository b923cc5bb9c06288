"""spacebot's simulation inside a user's own Drake diagram (`AddPlanSimulation`),
and the whole diagram's exported ports (`MakeSimulationDiagram`)."""

import numpy as np
import pytest
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RotationMatrix
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem, TriggerType
from pydrake.systems.primitives import LogVectorOutput

from spacebot.config.files import REFERENCE_TASK_URL
from spacebot.planning import LoadTask, PlanPath
from spacebot.simulation.diagram import (
    INPUT_PORT_NAMES,
    OUTPUT_PORT_NAMES,
    AddPlanSimulation,
    MakeSimulationDiagram,
)
from spacebot.simulation.options import VariantOptions
from spacebot.simulation.run import (
    AdvancePlanSimulation,
    InitializePlanSimulator,
    Simulate,
)

# The PD base hold on a plant with +-3 % mass and inertia errors: the base
# moves by tens of micrometres, a displacement worth comparing.
VARIANT = "model-error"


@pytest.fixture(scope="module")
def plan():
    return PlanPath(LoadTask(REFERENCE_TASK_URL, num_points=200))


class BaseCentreOfMass(LeafSystem):
    """The user's own system: the base's centre of mass p_WBcm (3,) [m] in W,
    from its floating-joint pose [quaternion wxyz; p_WBo] (7,) and the
    centre of mass p_BBcm_B (3,) [m] in B."""

    def __init__(self, p_BBcm_B):
        super().__init__()
        self._p_BBcm_B = np.asarray(p_BBcm_B, dtype=float)
        self._pose = self.DeclareVectorInputPort("base_pose", 7)
        self.DeclareVectorOutputPort("p_WBcm", 3, self._calc)

    def _calc(self, context, output):
        pose = self._pose.Eval(context)
        wxyz = pose[:4] / np.linalg.norm(pose[:4])
        R_WB = RotationMatrix(Quaternion(wxyz)).matrix()
        output.SetFromVector(pose[4:] + R_WB @ self._p_BBcm_B)


def test_a_users_diagram_logs_what_simulate_reports(plan):
    """A user adds spacebot's simulation to their own builder, wires their
    own system (the base's centre of mass from the returned base_pose port)
    and loggers to the returned ports, builds and simulates: the largest
    displacement of their base centre of mass is `Simulate`'s
    max_base_displacement_m for the same plan and options, at the same
    sample times; their logged feedforward jet forces are the plan's
    feedforward T*(t) at the sample times, and their applied jet forces
    Simulate's."""
    options = VariantOptions(VARIANT)
    builder = DiagramBuilder()
    sim = AddPlanSimulation(builder, plan, options)
    com = builder.AddSystem(BaseCentreOfMass(sim.robot.p_BBcm_B))
    builder.Connect(sim.base_pose, com.get_input_port())
    forced = {TriggerType.kForced}  # logs where the simulator stops
    com_log = LogVectorOutput(com.get_output_port(), builder, publish_triggers=forced)
    ff_log = LogVectorOutput(sim.jet_forces_feedforward, builder, publish_triggers=forced)
    applied_log = LogVectorOutput(sim.jet_forces_applied, builder,
                                  publish_triggers=forced)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    InitializePlanSimulator(simulator, sim)
    AdvancePlanSimulation(simulator, diagram, sim)
    context = simulator.get_context()
    assert context.get_time() == pytest.approx(plan.duration + options.hold_s, abs=1e-12)

    result = Simulate(plan, VARIANT, options)
    log = com_log.FindLog(context)
    np.testing.assert_array_equal(log.sample_times(), result.t)
    p_WBcm = log.data().T
    displacement = np.linalg.norm(p_WBcm - p_WBcm[0], axis=1)
    # The base starts at X_WB = I: its centre of mass at p_BBcm_B.
    np.testing.assert_allclose(p_WBcm[0], sim.robot.p_BBcm_B, rtol=0, atol=1e-15)
    assert result.max_base_displacement_m > 1e-5  # a displacement worth comparing
    assert displacement.max() == pytest.approx(result.max_base_displacement_m,
                                               rel=1e-9, abs=1e-12)

    # The plan's jet forces [N], as the plan gives them (not through spacebot's
    # diagram): the feedforward is played one interval at a time, and the
    # value logged just before a grid time is the interval's own.
    t = ff_log.FindLog(context).sample_times()
    nj = sim.robot.num_jets
    T_star = plan.FeedforwardTrajectory(hold_s=options.hold_s).vector_values(t)[:nj].T
    logged = ff_log.FindLog(context).data().T
    assert logged.shape == (len(result.t), nj)
    np.testing.assert_allclose(logged, T_star, rtol=0,
                               atol=1e-12 * np.abs(T_star).max())
    np.testing.assert_array_equal(applied_log.FindLog(context).data().T,
                                  result.jet_applied)


def test_the_whole_diagram_exports_its_ports_by_name(plan):
    """MakeSimulationDiagram exports the record's ports by name; the exported
    base_pose is the plant's base pose (identity at the plan's start) and the
    applied joint torques are the plan's, within the motors' limits."""
    options = VariantOptions("nominal")
    built = MakeSimulationDiagram(plan, options)
    diagram = built.diagram
    outputs = [diagram.get_output_port(i).get_name()
               for i in range(diagram.num_output_ports())]
    inputs = [diagram.get_input_port(i).get_name()
              for i in range(diagram.num_input_ports())]
    assert tuple(outputs) == OUTPUT_PORT_NAMES
    assert outputs == [
        "state", "body_poses", "base_pose", "jet_forces_feedforward",
        "jet_forces_feedback", "jet_forces_commanded", "jet_forces_applied",
        "jet_spatial_forces", "joint_torques_commanded", "joint_torques_applied",
    ]
    assert tuple(inputs) == INPUT_PORT_NAMES == ("applied_generalized_force",)
    assert built.parts.wheel_torques_applied is None  # mode held

    simulator = Simulator(diagram)
    InitializePlanSimulator(simulator, built.parts)
    context = simulator.get_context()
    np.testing.assert_array_equal(
        diagram.GetOutputPort("base_pose").Eval(context), [1, 0, 0, 0, 0, 0, 0])
    nj, na = built.robot.num_jets, built.robot.num_arm_joints
    assert diagram.GetOutputPort("state").Eval(context).shape == (
        built.plant.num_multibody_states(),)
    T0 = plan.FeedforwardTrajectory(hold_s=options.hold_s).value(0.0)[:, 0]
    np.testing.assert_array_equal(
        diagram.GetOutputPort("jet_forces_feedforward").Eval(context), T0[:nj])
    np.testing.assert_array_equal(
        diagram.GetOutputPort("jet_forces_feedback").Eval(context), np.zeros(nj))
    limits = built.parts.motor_capability_Nm
    np.testing.assert_array_equal(
        diagram.GetOutputPort("joint_torques_applied").Eval(context),
        np.clip(T0[nj:], -limits, limits))
    assert len(diagram.GetOutputPort("body_poses").Eval(context)) == (
        built.plant.num_bodies())
    assert na == len(limits)
