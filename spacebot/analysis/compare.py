"""One task in several actuation modes, side by side (`python -m spacebot
compare`): the planned time, the jets' impulse and propellant, the base's
largest displacement and rotation in simulation, and the wheels' peak torque
and stored momentum."""

from __future__ import annotations

import dataclasses
import os
from typing import Optional, Sequence

import numpy as np

from spacebot.config.system import load_system_config
from spacebot.config.task import load_task_config
from spacebot.core.errors import ConfigError
from spacebot.dynamics.actuation import (
    FreeFloating,
    HeldBase,
    ParseActuation,
    ReactionWheels,
)
from spacebot.planning import PlanPath
from spacebot.search import LoadTask
from spacebot.simulation.run import Simulate


@dataclasses.dataclass
class ModeComparison:
    """One row a mode: modes (R,) (`spacebot.dynamics.actuation.Actuation`),
    the plans and their simulations."""

    task: str
    modes: list
    plans: list
    simulations: list

    def Summary(self) -> dict:
        """Per mode: time_s, total_impulse_Ns, propellant_kg,
        max_base_displacement_m, max_base_rotation_rad, max_path_error_m,
        binding, the path's clearance (min_clearance_m, closest_pair,
        closest_at_S_m, clearance_lower_bound_m), and in wheels mode
        peak_wheel_torque_Nm, peak_wheel_momentum_Nms (per wheel),
        max_wheel_momentum_Nms (in simulation)."""
        rows = {}
        for mode, plan, sim in zip(self.modes, self.plans, self.simulations):
            plan_summary, sim_summary = plan.Summary(), sim.Summary()
            row = {key: plan_summary[key] for key in (
                "time_s", "total_impulse_Ns", "propellant_kg", "binding")}
            if plan.clearance is not None:
                row.update(plan.clearance.Summary())
            row.update({key: sim_summary[key] for key in (
                "max_base_displacement_m", "max_base_rotation_rad", "max_path_error_m")})
            if mode.uses_wheels:
                row["peak_wheel_torque_Nm"] = plan_summary["peak_wheel_torque_Nm"]
                row["peak_wheel_momentum_Nms"] = plan_summary["peak_wheel_momentum_Nms"]
                row["max_wheel_momentum_Nms"] = sim_summary["max_wheel_momentum_Nms"]
            rows[mode.name] = row
        margin = self.plans[0].problem.margin if self.plans else 0.0
        return {"task": self.task, "modes": [m.name for m in self.modes], "margin": margin,
                "results": rows}

    def Table(self) -> str:
        """The comparison as a short text table."""
        lines = [f"{'mode':8s} {'time s':>9s} {'impulse N s':>12s} {'base m':>9s} "
                 f"{'base rad':>9s} {'wheel N m':>10s} {'wheel N m s':>12s}"]
        for mode, row in self.Summary()["results"].items():
            tau = max(row.get("peak_wheel_torque_Nm", [0.0]))
            h = max(row.get("peak_wheel_momentum_Nms", [0.0]))
            lines.append(
                f"{mode:8s} {row['time_s']:9.4f} {row['total_impulse_Ns']:12.4f} "
                f"{row['max_base_displacement_m']:9.3g} {row['max_base_rotation_rad']:9.3g}"
                f" {tau:10.4g} {h:12.4g}")
        return "\n".join(lines)


def ParseModes(text: Optional[str]) -> Optional[list]:
    """A comma-separated list of modes (None: None); ConfigError naming an
    unknown one."""
    if text is None:
        return None
    modes = [m.strip() for m in text.split(",") if m.strip()]
    if not modes:
        raise ConfigError("--modes: give at least one mode")
    return list(dict.fromkeys(ParseActuation(m, "--modes") for m in modes))


def DefaultModes(task) -> list:
    """The modes a task can be flown in: held (base-frame paths only), free,
    and wheels when its system has reaction wheels."""
    config = load_task_config(task)
    modes = [HeldBase] if config.frame == "base" else []
    modes.append(FreeFloating)
    if load_system_config(config.system).reaction_wheels:
        modes.append(ReactionWheels)
    return modes


def CompareModes(task: "str | os.PathLike", modes: Optional[Sequence[str]] = None,
                 num_points: int = 1000, method: Optional[str] = None,
                 margin: float = 0.0,
                 payload_mass_kg: Optional[float] = None) -> ModeComparison:
    """Plans and simulates (nominal) task in each of modes (None:
    `DefaultModes`; names or actuations), each planned with the control
    margin (`WithMargin`) and the task's payload (its mass payload_mass_kg
    when given; 0: none)."""
    modes = (DefaultModes(task) if modes is None
             else [ParseActuation(m, "modes") for m in modes])
    plans, sims = [], []
    for mode in modes:
        problem = LoadTask(task, num_points, mode=mode,
                           payload_mass_kg=payload_mass_kg).WithMargin(margin)
        if problem.actuation.name != "free":
            # The residual bound is for the free-floating base the wings ring
            # up on; held or on wheels the base is not free to swing them.
            problem = dataclasses.replace(problem, max_residual_deflection_rad=None)
        plan = PlanPath(problem, method)
        plans.append(plan)
        sims.append(Simulate(plan, "nominal"))
    return ModeComparison(os.fspath(task), modes, plans, sims)


def MaxBaseMotion(comparison: ModeComparison) -> np.ndarray:
    """(R, 2): the largest base displacement [m] and rotation [rad] a mode."""
    return np.array([[s.max_base_displacement_m, s.max_base_rotation_rad]
                     for s in comparison.simulations])

