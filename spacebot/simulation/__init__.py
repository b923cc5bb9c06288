"""The simulation stage: verification of a plan by simulation.

A plan's feedforward (jet forces [N], joint torques [N m]) is played into
the full nonlinear floating-base model (a continuous Drake MultibodyPlant,
its jets a Propeller), through the simulated jets' and motors' saturation,
with optional feedback (a PD base hold through the jets, a joint PD), on/off
jets and departures of the simulated robot from the planning model; the
result is the logged motion and its metrics (base displacement [m] and
rotation [rad], path error [m], the actuators' demand over capability).

Modules:

- `options`: `SimulationOptions`, `VariantOptions`, `VARIANTS`,
  `DEFAULT_PWM_HZ`, `MOTOR_LIMITS` and their checks.
- `diagram`: `AddPlanSimulation` (adds the simulation to a given
  DiagramBuilder, returns the `PlanSimulation` record of its systems and
  ports) and `MakeSimulationDiagram` (the whole diagram, ports exported by
  name: `OUTPUT_PORT_NAMES`, `INPUT_PORT_NAMES`).
- `run`: `Simulate` (build, run, measure), `InitializePlanSimulator` and
  `AdvancePlanSimulation` (run a `PlanSimulation` in any diagram).
- `result`: `SimulationResult` (logs and metrics), `DemandPeak`.
- `simulated_plant`: the simulated plant's model errors and actuators.
- `controllers`: the base hold's jet feedback, the joint PD.
- `base_hold`: the base hold's PD laws (continuous, linear, sampled).
- `jets`: the feedback allocation, on/off (PWM) flight, the jets' impulse.
- `pwm`: the pulse-width modulator.
- `modes`: what the free and wheels modes add.
- `stepping`: how the simulator steps through a plan and logs.

Modules inside spacebot import from these submodules, not from this package.
"""

from spacebot.simulation.diagram import (
    INPUT_PORT_NAMES,
    OUTPUT_PORT_NAMES,
    AddPlanSimulation,
    MakeSimulationDiagram,
    PlanSimulation,
    SimulationDiagram,
)
from spacebot.simulation.options import (
    DEFAULT_PWM_HZ,
    MOTOR_LIMITS,
    VARIANTS,
    SimulationOptions,
    VariantOptions,
)
from spacebot.simulation.result import DemandPeak, SimulationResult
from spacebot.simulation.run import (
    AdvancePlanSimulation,
    InitializePlanSimulator,
    Simulate,
)

__all__ = [
    "DEFAULT_PWM_HZ",
    "INPUT_PORT_NAMES",
    "MOTOR_LIMITS",
    "OUTPUT_PORT_NAMES",
    "VARIANTS",
    "AddPlanSimulation",
    "AdvancePlanSimulation",
    "DemandPeak",
    "InitializePlanSimulator",
    "MakeSimulationDiagram",
    "PlanSimulation",
    "SimulationDiagram",
    "SimulationOptions",
    "SimulationResult",
    "Simulate",
    "VariantOptions",
]
